"""bench: the whole test stand in one process (plant, reference, controller, logger; or the
logger in a second process).

    ros2 run emva_ros bench [--config FILE] [--plant FILE] [--actuator-seed N]
                            [--sensing sensors|oracle] [--rpm N] [--cycles N]
                            [--controller NAME] [--out DIR] [--real-time-factor F]
                            [--recorder process|node]

Runs N engine cycles in lockstep on the EventsExecutor, records a bag in <run>/bag/, shows
progress, prints the valve events and writes <run>/summary.json (and <run>/events.jsonl as
they happen). The logger takes the loop's messages a millisecond at a time (emva/batch),
as a node in the bench's process (``recorder: node``, the default) or as a process of
its own (``process``, tools/recorder.py). DDS stays on loopback
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) with a domain id of its own unless both are set.
SIGINT (Ctrl-C) or SIGTERM stops it cleanly: the bag is closed and summary.json written,
exit status 130 or 143; a second signal stops it at once.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import random
import sys
import time
from collections import deque
from pathlib import Path
from typing import Any

from emva_ros.core.bench_config import (EXTERNAL, EXTERNAL_WAIT, NODES, SETTINGS,  # noqa: F401
                                        load_settings, node_parameters)
from emva_ros.core.controller import CONTROLLER_TYPE
from emva_ros.core.events import Totals
from emva_ros.core.observer import SENSING
from emva_ros.core.params import ConfigError
from emva_ros.nodes import planner
from emva_ros.stop import StopSignals
from emva_ros.wire import schema

# s: at the end, how long each node waits for a logger process to acknowledge what it was
# sent (a loaded 2-core machine took more than the in-process 1 s: a run lost 52 of 1753)
SETTLE_PROCESS = 10.0


def isolate_dds() -> None:
    """Keep discovery on loopback with a domain of our own (unless the user chose)."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 100)))


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog='bench', description=__doc__.split('\n')[0])
    ap.add_argument('--config', default='bench.yaml', help='bench settings YAML')
    ap.add_argument('--plant', help='plant parameter file: the actuator design (all nodes)')
    ap.add_argument('--actuator-seed', type=int, dest='actuator_seed',
                    help='-1: the nominal actuator; else the instance this seed draws from '
                    "the design's spread")
    ap.add_argument('--sensing', choices=SENSING,
                    help='sensors (the observer) or oracle (the true state)')
    ap.add_argument('--rpm', type=float)
    ap.add_argument('--cycles', type=int)
    ap.add_argument('--controller', choices=CONTROLLER_TYPE.choices + (EXTERNAL,),
                    help="a flight law, or 'external': wait for your controller node")
    ap.add_argument('--wait', type=float, default=EXTERNAL_WAIT,
                    help='with --controller external: seconds to wait for it')
    ap.add_argument('--out', help='results directory (a new run folder is made inside)')
    ap.add_argument('--name', help='run folder name (default: date and time)')
    ap.add_argument('--real-time-factor', type=float, dest='real_time_factor')
    ap.add_argument('--recorder', choices=('node', 'process'),
                    help="the logger in the bench's process (default) or in its own")
    ap.add_argument('--quiet', action='store_true', help='no progress line')
    ap.add_argument('--max-bag-size', type=int, dest='max_bag_size',
                    help='split the bag into a new .mcap beyond this many bytes')
    ap.add_argument('--max-bag-duration', type=float, dest='max_bag_duration',
                    help='split the bag after this many seconds of simulated time')
    ap.add_argument('--compression', choices=('none', 'zstd', 'lz4'),
                    help='MCAP chunk compression')
    return ap.parse_args(argv)


class Bench:
    """Builds the four nodes in one context and runs them to a cycle count."""

    def __init__(self, settings: dict[str, Any], run_dir: Path, quiet: bool = False) -> None:
        import rclpy
        from rclpy.parameter import Parameter

        from emva_ros.nodes.controller_node import ControllerNode
        from emva_ros.nodes.logger_node import LoggerNode
        from emva_ros.nodes.plant_node import PlantNode
        from emva_ros.nodes.reference_node import ReferenceNode

        self.settings, self.run_dir, self.quiet = settings, run_dir, quiet
        self.external = settings['controller'] == EXTERNAL
        self.in_process_logger = settings.get('recorder', 'node') == 'node'
        params = node_parameters(settings['parameters'])
        for node in ('plant', 'reference', 'controller'):
            params[node]['config'] = settings['plant']
        params['plant'].update(real_time_factor=settings['real_time_factor'],
                               actuator_seed=settings['actuator_seed'])
        params['reference']['rpm'] = settings['rpm']
        if not self.external:
            params['controller'].update(controller_type=settings['controller'],
                                        sensing=settings['sensing'])
        params['logger'].update(output_dir=str(run_dir), bag_name='bag',
                                **settings.get('logger', {}))
        for name, p in params.items():  # the plant publishes /clock; the others follow it
            p.setdefault('use_sim_time', name != 'plant')
        if not self.external and params['controller'].get('planner', 'process') == 'process':
            planner.start()  # its imports overlap with the nodes' start-up here
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        kinds = {'logger': LoggerNode, 'plant': PlantNode, 'reference': ReferenceNode,
                 'controller': ControllerNode}
        overrides = {n: [Parameter(k, value=v) for k, v in p.items()]
                     for n, p in params.items()}
        self.nodes: dict[str, Any] = {}
        if not self.in_process_logger:  # first, so that it is up when the loop starts
            from emva_ros.tools.recorder import RecorderProcess
            self.recorder = RecorderProcess(run_dir, params['logger'])
        try:
            for n in (('logger',) if self.in_process_logger else ()) + (
                    'plant', 'reference') + (() if self.external else ('controller',)):
                extra = {'publish_now': False} if n == 'plant' and not \
                    self.in_process_logger else {}  # its first period waits for announce()
                self.nodes[n] = kinds[n](context=self.context, parameter_overrides=overrides[n],
                                         **extra)
        except BaseException:  # a refused parameter: leave nothing running
            for node in self.nodes.values():
                node.destroy_node()
            self.context.try_shutdown()
            if not self.in_process_logger:
                self.recorder.close()
            raise
        from rclpy.experimental import EventsExecutor
        self.executor = EventsExecutor(context=self.context)
        for node in self.nodes.values():
            self.executor.add_node(node)
        self.plant = self.nodes['plant']
        self.logger = self.nodes['logger'] if self.in_process_logger else self.recorder
        self.event_log = EventLog(run_dir / 'events.jsonl')
        self.plant.event_hooks.append(self.event_log.add)
        self.closed = False
        ref = self.nodes['reference'].settings
        self.timing_problem = None if self.external else \
            self.nodes['controller'].ctl.timing_problem(ref, ref.rpm)
        if self.timing_problem and not quiet:
            print(f'warning: the valve timing cannot be met by the {settings["controller"]} '
                  f'law\'s flights on its model: {self.timing_problem}', file=sys.stderr)

    def cycle(self) -> float:
        """Engine cycles run so far (the plant's reference)."""
        return self.plant.engine_cycle()

    def wait_for_recorder(self) -> str | None:
        """The logger process subscribed to everything it records: then the plant sends
        its first period again (what went out before it is not counted). None, or why
        the bench cannot record."""
        from emva_ros.tools.recorder import wait_matched
        from emva_ros.nodes.logger_node import BATCHED
        topics = set(self.recorder.topics)
        if self.recorder.parameters.get('batched', True):  # those come in the batch
            topics = (topics - set(BATCHED)) | {schema.absolute(schema.BATCH)}
        why = wait_matched(list(self.nodes.values()), topics, self.recorder)
        if why is None:
            self.plant.announce()
        return why

    def wait_for_controller(self, timeout: float) -> bool:
        """External controller: spin until a node publishes emva/command (True), or
        ``timeout`` seconds of wall time pass (False)."""
        domain = os.environ.get('ROS_DOMAIN_ID', '0')
        print(f'waiting up to {timeout:.0f} s for a controller on /{schema.COMMAND} '
              f'(ROS_DOMAIN_ID={domain}, ROS_AUTOMATIC_DISCOVERY_RANGE='
              f'{os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "")}); the contract: '
              'msg_docs/controller_interface.md', file=sys.stderr, flush=True)
        end = time.monotonic() + timeout
        while time.monotonic() < end and self.context.ok():
            if self.plant.count_publishers(schema.COMMAND) > 0:
                return True
            self.executor.spin_once(timeout_sec=0.1)
        return False

    def run(self, stop: StopSignals | None = None, wait: float = EXTERNAL_WAIT
            ) -> dict[str, Any]:
        """Spin until the cycle count is reached or a stop signal comes (``stop``; else
        Ctrl-C); return the summary. With an external controller, first wait ``wait``
        seconds at most for it."""
        from rclpy.executors import ExternalShutdownException
        if not self.in_process_logger:
            why = self.wait_for_recorder()
            if why:
                return self.finish(0.0, 0.0, True, why)
        if self.external and not self.wait_for_controller(wait):
            return self.finish(0.0, 0.0, True, f'no controller published on '
                               f'{schema.COMMAND} within {wait:.0f} s')
        wall0, sim0 = time.monotonic(), self.plant.sim_time
        interrupted = False
        done = self.plant.stop_at_cycle(self.settings['cycles'])  # the plant then pauses
        period = 0.5 if sys.stderr.isatty() else 10.0
        shown = wall0
        try:
            while not done.done() and self.context.ok():
                if stop is not None and stop.requested:
                    interrupted = True
                    break
                self.executor.spin_until_future_complete(done, timeout_sec=0.1)
                if not self.quiet and time.monotonic() - shown >= period:
                    shown = time.monotonic()
                    self.progress(shown - wall0, self.plant.sim_time - sim0)
        except (KeyboardInterrupt, ExternalShutdownException):
            interrupted = True
        wall = time.monotonic() - wall0
        sim = self.plant.sim_time - sim0
        if not interrupted:
            self.drain()
        if not self.quiet:
            self.progress(wall, sim)
            print(file=sys.stderr)
        return self.finish(wall, sim, interrupted)

    def sent(self) -> dict[str, int]:
        """Messages published per recorded topic by the bench nodes."""
        recorded = self.logger.stats()['topics']
        total: dict[str, int] = {}
        for node in self.nodes.values():
            for topic, n in node.sent.items():
                if topic in recorded:
                    total[topic] = total.get(topic, 0) + n
        return total

    def drain(self, timeout: float = 5.0) -> bool:
        """Stop stepping and spin until the logger has every published message (a
        logger process: until the last commands are in; the acks are awaited at shutdown)."""
        self.plant.pause()
        self.plant.close()  # the event record in progress
        if not self.in_process_logger:  # its counts come when it stops: 50 ms for the
            until = time.monotonic() + 0.05  # answers to the last state
            while time.monotonic() < until and self.context.ok():
                self.executor.spin_once(timeout_sec=0.01)
            return True
        end = time.monotonic() + timeout
        while time.monotonic() < end and self.context.ok():
            got = self.logger.stats()['by_topic']
            if all(got.get(t, 0) >= n for t, n in self.sent().items()):
                return True  # (an external controller's commands are not counted here)
            self.executor.spin_once(timeout_sec=0.01)
        return False

    def progress(self, wall: float, sim: float) -> None:
        c, n = self.cycle(), self.settings['cycles']
        done = int(30 * min(c / n, 1.0))
        rtf = sim / wall if wall > 0 else 0.0
        tty = sys.stderr.isatty()
        print(f'{chr(13) if tty else ""}[{"#" * done}{"." * (30 - done)}] cycle {c:5.1f}/{n}  '
              f'sim {sim:7.3f} s  wall {wall:6.1f} s  rtf {rtf:5.2f}  '
              f'events {self.plant.event_count}', end='' if tty else '\n', file=sys.stderr,
              flush=True)

    def shutdown(self) -> None:
        """Destroy the nodes and shut the context down (once; a finished bench is)."""
        from emva_ros.nodes.common import settle
        if self.closed:
            return
        self.closed = True
        if self.in_process_logger:
            self.logger.close()  # the bag closed while its node still runs
        wait = 1.0 if self.in_process_logger else SETTLE_PROCESS
        for node in self.nodes.values():
            settle(node, wait)  # a logger in another process gets the last messages
        for node in self.nodes.values():
            node.destroy_node()
        self.executor.shutdown()
        if self.context.ok():
            self.context.try_shutdown()
        if not self.in_process_logger:  # after every ack: SIGINT, it drains and closes
            self.recorder.close()

    def finish(self, wall: float, sim: float, interrupted: bool,
               error: str | None = None) -> dict[str, Any]:
        """Close events and the bag, shut ROS down, write summary.json."""
        self.plant.close()  # the record in progress (kept even if it cannot be sent)
        self.shutdown()  # the bag closed (a logger process: after every acknowledgement)
        log = self.logger.stats()
        sent = self.sent()
        own = self.nodes.get('controller')
        controller = own.value('controller_type') if own else EXTERNAL
        model = own.value('model') if own else None
        cycles = max(int(self.cycle()), 1)
        counters = self.plant.counters()
        events = self.event_log
        events.close()
        info = self.plant.info()
        summary = {
            'sim_time_s': sim, 'wall_time_s': wall,
            'real_time_factor': sim / wall if wall > 0 else None,
            'controller': controller,
            'sensing': self.settings['sensing'] if own else EXTERNAL,
            'model': model, 'error': error,
            'plant': info['config'], 'actuator_seed': info['actuator_seed'],
            'actuator': info['actuator'], 'actuator_figures': info['actuator_figures'],
            'rpm': self.settings['rpm'], 'cycles': cycles, 'interrupted': interrupted,
            'control_steps': counters['control_steps'],
            'bag': log['bags'][0] if log['bags'] else None,
            'bag_messages': log['written'], 'logger_errors': log['errors'],
            'published': sent, 'recorded': log['by_topic'],
            'stale_commands': counters['stale_commands'],
            'repeat_commands': counters['repeat_commands'], 'resends': counters['resends'],
            'timing_problem': self.timing_problem,
            'events_file': str(events.path), 'event_count': events.count,
            'totals': events.totals.result(cycles, self.settings['rpm']), 'events': None,
        }
        events.write_summary(self.run_dir / 'summary.json', summary)
        summary['events'] = list(events.recent)
        return summary


class EventLog:
    """The run's valve events as they close: each row (``event_row``) appended to
    events.jsonl at once (a crash keeps them), the totals accumulated (``Totals``), the
    last ``RECENT`` rows at hand; its memory does not grow with the run."""

    RECENT = 1000

    def __init__(self, path: Path) -> None:
        self.path, self.count = path, 0
        self.file = open(path, 'w')  # noqa: SIM115 - closed by close()
        self.totals = Totals()
        self.recent: deque[dict] = deque(maxlen=self.RECENT)

    def add(self, event: dict) -> None:
        """A closed event (``ValveEvent.as_dict()``)."""
        row = event_row(event)
        self.totals.add(event)
        self.recent.append(row)
        self.count += 1
        self.file.write(json.dumps(row) + '\n')
        self.file.flush()

    def close(self) -> None:
        self.file.close()

    def write_summary(self, path: Path, summary: dict[str, Any]) -> None:
        """summary.json with every event (streamed from events.jsonl, not held)."""
        head, tail = json.dumps(summary, indent=2).split('"events": null')
        with open(path, 'w') as out, open(self.path) as rows:
            out.write(head + '"events": [')
            for n, line in enumerate(rows):
                out.write((',\n    ' if n else '\n    ') + line.rstrip('\n'))
            out.write('\n  ]' if self.count else ']')
            out.write(tail)


def event_row(e: dict) -> dict[str, Any]:
    """A valve event (SI) as a summary row with units in the keys."""
    def ms(v: float | None) -> float | None:
        return None if v is None else v * 1e3
    return {'cycle': e['cycle'], 'kind': e['kind'], 'command_crank_deg': e['command_crank_deg'],
            'requested_deg': e['requested_deg'], 'command_time_s': e['command_time'],
            'transition_time_ms': ms(e['transition_time']),
            'timing_error_deg': e['timing_error_deg'],
            'landing_velocity_m_s': e['landing_velocity'],
            'seating_velocity_m_s': e['seating_velocity'],
            'face_bounces': e['face_bounces'], 'face_bounce_height_m': e['face_bounce_height'],
            'seat_bounces': e['seat_bounces'], 'seat_bounce_height_m': e['seat_bounce_height'],
            'face_bounce_velocity_m_s': e['face_bounce_velocity'],
            'seat_bounce_velocity_m_s': e['seat_bounce_velocity'], 'settled': e['settled'],
            'peak_current_a': e['peak_current'], 'holding_current_a': e['holding_current'],
            'energy_j': e['energy'], 'copper_loss_j': e['copper_loss'],
            'magnet_work_j': e['magnet_work'], 'missed': e['missed'], 'failure': e['failure']}


def print_table(summary: dict[str, Any]) -> None:
    """The valve events as a fixed-width table, then the totals."""
    head = ('cycle', 'kind', 'req deg', 'timing', 't 5-95 ms', 'land m/s', 'seat m/s',
            'bounces', 'peak A', 'energy J', 'note')
    print('  '.join(f'{h:>9}' for h in head))

    def fmt(v: float | None, f: str) -> str:
        return '        -' if v is None else format(v, f)
    if summary['event_count'] > len(summary['events']):
        print(f"(the last {len(summary['events'])} of {summary['event_count']} events; all "
              f"in {summary['events_file']} and summary.json)")
    for e in summary['events']:
        print('  '.join([f'{e["cycle"]:>9}', f'{e["kind"]:>9}',
                         fmt(e['requested_deg'], '9.1f'), fmt(e['timing_error_deg'], '+9.1f'),
                         fmt(e['transition_time_ms'], '9.2f'),
                         fmt(e['landing_velocity_m_s'], '9.3f'),
                         fmt(e['seating_velocity_m_s'], '9.3f'),
                         f'{e["face_bounces"]:>4}/{e["seat_bounces"]:<4}',
                         fmt(e['peak_current_a'], '9.1f'), fmt(e['energy_j'], '9.3f'),
                         f'{"FAILED" if e["missed"] else "" if e["settled"] else "unsettled":>9}']))
    t = summary['totals']
    seed = summary['actuator_seed']
    how = 'an external controller' if summary['model'] is None else \
        f'controller on the {summary["model"]} model through its {summary["sensing"]}'
    print(f'\n{summary["controller"]} at {summary["rpm"]:.0f} rpm, {summary["cycles"]} cycles, '
          f'{"nominal actuator" if seed < 0 else f"actuator seed {seed}"} of '
          f'{Path(summary["plant"]).name}, {how}: {summary["sim_time_s"]:.3f} s simulated in '
          f'{summary["wall_time_s"]:.1f} s (real-time factor '
          f'{summary["real_time_factor"] or 0:.2f})')
    for k, v in t.items():
        text = '-' if v is None else (f'{v:.4g}' if isinstance(v, float) else str(v))
        print(f'  {k:28s} {text}')


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv if argv is not None else sys.argv[1:])
    try:
        settings = load_settings(args.config)
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    for key in ('plant', 'actuator_seed', 'sensing', 'rpm', 'cycles', 'controller', 'out',
                'real_time_factor', 'recorder'):
        if getattr(args, key) is not None:
            settings[key] = getattr(args, key)
    isolate_dds()
    name = args.name or datetime.datetime.now().strftime('%Y%m%d_%H%M%S')
    run_dir = Path(settings['out']) / name
    if run_dir.exists():
        print(f'error: {run_dir} exists: results are never overwritten', file=sys.stderr)
        return 2
    logger = {k: v for k, v in (('max_file_size', args.max_bag_size),
                                ('max_bag_duration', args.max_bag_duration),
                                ('compression', args.compression)) if v is not None}
    settings['logger'] = logger
    run_dir.mkdir(parents=True)
    # SIGINT or SIGTERM raise Stopped in the executor's callbacks (a busy EventsExecutor
    # does not return to check a flag): run() stops, closes the bag, writes the summary
    with StopSignals(interrupt=True) as stop:
        try:
            try:
                bench = Bench(settings, run_dir, args.quiet)
            except ConfigError as exc:
                print(f'error: {exc}', file=sys.stderr)
                return 2
            summary = bench.run(stop, args.wait)
        finally:
            planner.stop()  # the controller's plan worker: a set-up in progress is dropped
    if summary['error']:
        print(f'error: {summary["error"]}; bag: {summary["bag"]}', file=sys.stderr)
        return 3
    print_table(summary)
    print(f'\nbag: {summary["bag"]}\nsummary: {run_dir / "summary.json"}')
    if summary['interrupted']:
        return stop.exit_code or 130
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
