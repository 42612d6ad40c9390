"""Benchmarks of the bench, each beside a baseline measured in the same run.

    python -m emva_ros.tools.benchmark [--quick] [--json FILE]

1. ping-pong ceiling: JointState out, Float64 back between two nodes in one process, with
   the EventsExecutor (what the bench uses; measured before each run of (2), median
   reported) and the SingleThreadedExecutor;
2. the bench in one process: lockstep, 10 kHz, logging on: real-time factor and control
   steps/s (median of three runs), each as a fraction of the ceiling measured just
   before it (median);
3. where recording goes (the topology table): the loop alone (nothing per period
   recorded), with the logger in its process taking batches (the default) or every
   per-period message, with the logger in a second process either way (rounds of all
   five alternate; medians), and the four nodes as separate processes (as separate
   ``ros2 run`` commands);
4. the plant core alone: compute per control period beside ``solve_ivp`` (DOP853,
   rtol 1e-10) per period;
5. the logger alone: messages/s recorded and messages lost, delivered one by one and in
   emva/batch messages of a millisecond's worth (40);
6. peak memory of the bench process and its growth over a 10x longer run;
7. a live change that re-plans (``hold_current``): the set-up's time and the loop's speed
   meanwhile against its speed just before, with the plans made by the controller's
   planner process (the default) and in a thread of the bench's process.

Speed is only ever reported here, never asserted in tests (these machines are noisy).
DDS stays on loopback with a domain of its own.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from statistics import median_high

from emva_ros.stop import stop_process

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(101, 200)))

NODES = ('logger', 'plant', 'reference', 'controller')  # started in this order


def ping_pong(executor_name: str, trips: int) -> float:
    """Round trips per second between two nodes in one process."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        a, b = rclpy.create_node('ping', context=ctx), rclpy.create_node('pong', context=ctx)
        pub = a.create_publisher(JointState, 'bench_ping', 10)
        back = b.create_publisher(Float64, 'bench_pong', 10)
        count = [0]
        msg = JointState(name=['armature', 'valve'], position=[0.0, 0.0])

        def on_ping(m):
            back.publish(Float64(data=float(len(m.position))))

        def on_pong(_):
            count[0] += 1
            if count[0] < trips:
                pub.publish(msg)
        b.create_subscription(JointState, 'bench_ping', on_ping, 10)
        a.create_subscription(Float64, 'bench_pong', on_pong, 10)
        ex = (EventsExecutor if executor_name == 'events' else SingleThreadedExecutor)(
            context=ctx)
        ex.add_node(a)
        ex.add_node(b)
        end = time.monotonic() + 10
        while pub.get_subscription_count() == 0 or back.get_subscription_count() == 0:
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() > end:
                raise RuntimeError('ping-pong nodes never matched')
        t0 = time.perf_counter()
        pub.publish(msg)
        while count[0] < trips:
            ex.spin_once(timeout_sec=1.0)
        rate = trips / (time.perf_counter() - t0)
        ex.shutdown()
        return rate
    finally:
        rclpy.shutdown(context=ctx)


def bench_in_process(cycles: float, rpm: float = 3000.0, logger: dict | None = None,
                     recorder: str = 'node') -> dict:
    """Lockstep bench, logging on: achieved real-time factor and steps/s. ``logger``:
    parameters of its logger; ``recorder``: 'node' (in the bench's process) or 'process'."""
    import psutil

    from emva_ros.tools.bench import Bench, load_settings
    s = load_settings('bench.yaml')
    s.update(cycles=max(int(cycles), 1), rpm=rpm, recorder=recorder)
    s['logger'] = logger or {}
    run_dir = Path(tempfile.mkdtemp()) / 'run'
    run_dir.mkdir()
    bench = Bench(s, run_dir, quiet=True)
    summary = bench.run()
    published = sum(summary['published'].values())
    return {'sim_time_s': summary['sim_time_s'], 'wall_time_s': summary['wall_time_s'],
            'real_time_factor': summary['real_time_factor'],
            'steps_per_s': summary['control_steps'] / summary['wall_time_s'],
            'messages_recorded': summary['bag_messages'], 'bag': summary['bag'],
            'published': published, 'messages_lost': published - summary['bag_messages'],
            'rss_mb': psutil.Process().memory_info().rss / 2**20}


EVENTS_ONLY = {'topics': ['/emva/valve_events']}
TOPOLOGIES = {  # name: (logger parameters, where the logger runs)
    'loop alone (events recorded only)': (EVENTS_ONLY, 'node'),
    'loop + logger, one process, batches': ({}, 'node'),
    'loop + logger, one process, per period': ({'batched': False}, 'node'),
    'loop | logger in a 2nd process, batches': ({}, 'process'),
    'loop | logger in a 2nd process, per period': ({'batched': False}, 'process'),
}


def topologies(cycles: int, rounds: int) -> dict:
    """Real-time factor of each arrangement of the recording (TOPOLOGIES), rounds of all
    of them alternating; medians, with messages recorded against those published."""
    runs: dict[str, list[dict]] = {name: [] for name in TOPOLOGIES}
    for _ in range(rounds):
        for name, (logger, recorder) in TOPOLOGIES.items():
            runs[name].append(bench_in_process(cycles, logger=logger, recorder=recorder))
    out = {}
    for name, rs in runs.items():
        rtfs = [r['real_time_factor'] for r in rs]
        out[name] = {'real_time_factor': median_high(rtfs), 'runs': rtfs,
                     'published': rs[-1]['published'],
                     'recorded': rs[-1]['messages_recorded']}
    return out


def bench_processes(window: float) -> dict:
    """The four nodes as separate processes; real-time factor from /clock over a window."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from emva_ros.tools.ros2run import resolve
    tmp = Path(tempfile.mkdtemp())
    from emva_ros.core.params import resolve_config
    params = str(resolve_config('nodes.yaml'))
    procs = [subprocess.Popen([str(resolve('emva_ros', n)), '--ros-args', '--params-file',
                               params, '-p', f'output_dir:={tmp}'] if n == 'logger' else
                              [str(resolve('emva_ros', n)), '--ros-args', '--params-file',
                               params], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
             for n in NODES]
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node('bench_probe', context=ctx)
        last = [None]
        node.create_subscription(Clock, '/clock', lambda m: last.__setitem__(0, m.clock), 10)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)

        def sim_now() -> float | None:
            c = last[0]
            return None if c is None else c.sec + c.nanosec * 1e-9

        end = time.monotonic() + 30
        first = None
        while time.monotonic() < end:  # wait until the loop runs
            ex.spin_once(timeout_sec=0.05)
            now = sim_now()
            if now is not None and first is not None and now > first + 1e-3:
                break
            first = now if first is None else first
        t0, s0 = time.monotonic(), sim_now()
        while time.monotonic() < t0 + window:
            ex.spin_once(timeout_sec=0.05)
        t1, s1 = time.monotonic(), sim_now()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
        # a node starved of the CPU may still be building its plans (a stop waits for
        # them): one that has not exited 20 s after its SIGINT is killed and counted
        killed = [n for n, p in zip(NODES, procs) if not stop_process(p, 20.0)]
    if s0 is None or s1 is None:
        return {'real_time_factor': 0.0, 'steps_per_s': 0.0, 'killed': killed}
    rtf = (s1 - s0) / (t1 - t0)
    return {'real_time_factor': rtf, 'steps_per_s': rtf / 1e-4, 'killed': killed}


def plant_core(periods: int) -> dict:
    """Plant compute per 100 us control period, beside solve_ivp per period."""
    import numpy as np
    from scipy.integrate import solve_ivp

    from emva_ros.core.controller import ValveController
    from emva_ros.core.params import load_plant_params
    from emva_ros.core.plant import Plant
    from emva_ros.core.simulation import measure
    p = load_plant_params('paper.yaml')
    plant = Plant(p)
    plant.reset('closed', current_upper=9.0)
    ctl = ValveController(p, law='open_loop', phase='closed')
    inputs = []
    for _ in range(periods):  # a release-flight-catch: the same inputs for both
        volts = ctl.step(measure(plant), True)
        plant.step(*volts)
        inputs.append(plant.applied)
    plant.reset('closed', current_upper=9.0)
    y0 = list(plant.y)
    t0 = time.perf_counter()
    for vu, vl in inputs:
        plant.step(vu, vl)
    rk4 = (time.perf_counter() - t0) / periods
    y = np.array(y0)
    t0 = time.perf_counter()
    for vu, vl in inputs:
        y = solve_ivp(lambda t, s: plant.rhs(s, vu, vl, 0.0), (0.0, plant.period), y,
                      method='DOP853', rtol=1e-10, atol=1e-13).y[:, -1]
    ref = (time.perf_counter() - t0) / periods
    return {'plant_us_per_period': rk4 * 1e6, 'solve_ivp_us_per_period': ref * 1e6,
            'speedup': ref / rk4}


def logger_alone(messages: int, batch: int = 0) -> dict:
    """Publish serialized JointStates as fast as possible to a logger in the same
    process: one message each (``batch`` 0) or ``batch`` to an emva/batch message."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from std_msgs.msg import UInt8MultiArray

    from emva_ros.nodes.common import BATCH_QOS, EVENT_QOS
    from emva_ros.nodes.logger_node import LoggerNode
    from emva_ros.wire import schema
    from emva_ros.wire.batch import BatchEncoder
    from emva_ros.wire.cdr import JointStateEncoder
    topic = schema.absolute(schema.STATE)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    tmp = tempfile.mkdtemp()
    try:
        logger = LoggerNode(context=ctx, parameter_overrides=[
            Parameter('topics', value=[topic]), Parameter('output_dir', value=tmp),
            Parameter('bag_name', value='b'), Parameter('batched', value=batch > 0)])
        src = rclpy.create_node('bench_source', context=ctx)
        pub = src.create_publisher(UInt8MultiArray, schema.absolute(schema.BATCH),
                                   BATCH_QOS) if batch else \
            src.create_publisher(JointState, topic, EVENT_QOS)
        ex = EventsExecutor(context=ctx)
        ex.add_node(logger)
        ex.add_node(src)
        end = time.monotonic() + 10
        while pub.get_subscription_count() == 0 and time.monotonic() < end:
            logger.subscribe_pending()
            ex.spin_once(timeout_sec=0.05)
        encode = JointStateEncoder(schema.STATE_LAYOUT.joints).encode
        batcher = BatchEncoder([topic])
        t0 = time.perf_counter()
        for k in range(messages):
            data = encode(k * 100_000, (float(k), 0.0, 0.0, 0.0), (0.0,) * 4, (0.0,) * 4)
            if batch:
                batcher.add(0, k * 100_000, data)
                if len(batcher) < batch and k < messages - 1:
                    continue  # the batch is not full yet
                data = batcher.take()
            pub.publish(data)
            ex.spin_once(timeout_sec=0.0)
        while logger.written < messages and time.perf_counter() - t0 < 60:
            ex.spin_once(timeout_sec=0.01)
        dt = time.perf_counter() - t0
        logger.close()
        return {'messages_per_s': logger.written / dt, 'sent': messages, 'batch': batch,
                'recorded': logger.written, 'lost': messages - logger.written}
    finally:
        rclpy.shutdown(context=ctx)


def compression(cycles: int) -> dict:
    """A bench bag's messages written again with no, zstd and lz4 chunk compression:
    write throughput [msg/s] and file size, against no compression in the same run."""
    from emva_ros.wire.bag import BagWriter
    from emva_ros.wire.reindex import read_complete
    bench = bench_in_process(cycles)
    msgs = [m for f in sorted(Path(bench['bag']).glob('*.mcap')) for m in read_complete(f)]
    out: dict = {'messages': len(msgs)}
    for kind in ('none', 'zstd', 'lz4'):
        tmp = Path(tempfile.mkdtemp()) / 'b'
        t0 = time.perf_counter()
        w = BagWriter(tmp, compression=kind)
        for topic, msgtype, _, t, data in msgs:
            if topic not in w.topics:
                w.add_topic(topic, msgtype)
            w.write(topic, t, data)
        w.close()
        dt = time.perf_counter() - t0
        out[kind] = {'messages_per_s': len(msgs) / dt,
                     'bytes': sum(f.stat().st_size for f in tmp.glob('*.mcap'))}
    return out


def memory(cycles: int) -> dict:
    """Peak RSS of a bench process, and its growth from a run to one 10x longer."""
    code = ('import resource, sys; from emva_ros.tools.benchmark import bench_in_process; '
            'r = bench_in_process({n}); '
            'print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)')
    peaks = []
    for n in (cycles, 10 * cycles):
        out = subprocess.run([sys.executable, '-c', code.format(n=n)], capture_output=True,
                             text=True, timeout=3600, check=True)
        peaks.append(float(out.stdout.strip().splitlines()[-1]))
    return {'peak_rss_mb_short': peaks[0], 'peak_rss_mb_long': peaks[1],
            'growth_mb': peaks[1] - peaks[0], 'cycles_short': cycles,
            'cycles_long': 10 * cycles}


def sweep_scaling(points: int, cycles: int, repeats: int) -> dict:
    """Study points per second on warmed LocalClusters of 1 and of 2 workers (the same
    points, the two clusters' runs alternating ``repeats`` times; medians), memory per
    worker, and one point's cost against a bench run of its cycles."""
    from distributed import Client

    from emva_ros.study.runner import Journal, local_cluster, run_study
    from emva_ros.study.spec import parse_study
    body = {'cycles': cycles, 'grid': {'controller': ['pid', 'lqr'],
                                       'actuator_seed': {'range': [-1, points // 2 - 1]}}}
    study = parse_study(body)
    out: dict = {'points': study.size(), 'cycles': cycles}
    clusters = {n: local_cluster(n) for n in (1, 2)}
    try:
        for n, cluster in clusters.items():  # imports, plans and numba caches per worker
            warm = parse_study({**body, 'cycles': 1, 'grid': {
                'controller': ['pid', 'lqr'], 'actuator_seed': [-1] * n}})
            run_study(warm, Path(tempfile.mkdtemp()), cluster.scheduler_address)
        rates: dict[int, list[float]] = {1: [], 2: []}
        walls: dict[int, list[float]] = {1: [], 2: []}
        for _ in range(repeats):
            for n, cluster in clusters.items():
                folder = Path(tempfile.mkdtemp())
                t0 = time.perf_counter()
                run_study(study, folder, cluster.scheduler_address)
                rates[n].append(study.size() / (time.perf_counter() - t0))
                walls[n] += [r['wall_s'] for r in Journal(folder).rows().values()]
        for n, cluster in clusters.items():
            with Client(cluster) as client:
                rss = client.run(lambda: __import__('psutil').Process().memory_info().rss)
            out[f'points_per_s_{n}'] = median_high(rates[n])
            out[f'points_per_s_{n}_runs'] = rates[n]
            out[f'worker_rss_mb_{n}'] = max(rss.values()) / 2**20
            out[f'point_wall_s_{n}'] = median_high(walls[n])
    finally:
        for cluster in clusters.values():
            cluster.close()
    out['speedup_2_vs_1'] = out['points_per_s_2'] / out['points_per_s_1']
    out['point_wall_s'] = median_high(walls[1] + walls[2])
    out['bench_wall_s'] = bench_in_process(cycles)['wall_time_s']
    out['bench_vs_point'] = out['bench_wall_s'] / out['point_wall_s']
    return out


def run(quick: bool) -> dict:
    trips = 2000 if quick else 20000
    res = {'machine': f'{platform.node()} {platform.processor() or platform.machine()}, '
                      f'{os.cpu_count()} cores, Python {platform.python_version()}',
           'date': time.strftime('%Y-%m-%d %H:%M')}
    # The ceiling moves with the machine's load from minute to minute, so each bench run
    # is paired with a ping-pong measured just before it; the medians are reported.
    runs = []
    for _ in range(1 if quick else 3):
        ceiling = ping_pong('events', trips)
        b = bench_in_process(1 if quick else 25)  # 25 cycles = 1 s at 3000 rpm
        b['ceiling_round_trips_per_s'] = ceiling
        b['fraction_of_ping_pong'] = b['steps_per_s'] / ceiling
        runs.append(b)
    ceilings = [b['ceiling_round_trips_per_s'] for b in runs]
    fractions = [b['fraction_of_ping_pong'] for b in runs]
    res['ping_pong'] = {'events_round_trips_per_s': median_high(ceilings),
                        'events_runs': ceilings,
                        'single_threaded_round_trips_per_s': ping_pong('single', trips // 4)}
    by_steps = sorted(runs, key=lambda b: b['steps_per_s'])
    res['bench'] = dict(by_steps[len(runs) // 2])  # the median run (these machines are noisy)
    res['bench']['real_time_factor_runs'] = [b['real_time_factor'] for b in runs]
    res['bench']['fraction_runs'] = fractions
    res['bench']['fraction_of_ping_pong'] = median_high(fractions)
    res['topologies'] = topologies(1 if quick else 25, 1 if quick else 3)
    res['processes'] = bench_processes(2.0 if quick else 10.0)
    res['plant_core'] = plant_core(100 if quick else 1000)
    res['logger'] = logger_alone(2000 if quick else 50000)
    res['logger_batched'] = logger_alone(4000 if quick else 200000, batch=40)
    res['memory'] = memory(1 if quick else 5)
    res['compression'] = compression(1 if quick else 5)
    res['sweep'] = sweep_scaling(8 if quick else 40, 1 if quick else 5, 1 if quick else 3)
    res['replan'] = replan(1 if quick else 3, 2.0 if quick else 5.0)
    return res


def compression_row(c: dict, kind: str) -> tuple[str, str, str]:
    """A row of the table for one chunk compression, against none."""
    k, none = c[kind], c['none']
    return (f'bag writer, {kind} chunks', f"{k['messages_per_s']:.0f} msg/s, "
            f"{k['bytes'] / 2**20:.1f} MB", f"{k['messages_per_s'] / none['messages_per_s']:.2f}"
            f" of none's speed, {k['bytes'] / none['bytes']:.2f} of its size")


def topology_row(name: str, t: dict, all_: dict) -> tuple[str, str, str]:
    """A row of the topology table: RTF (median) against the loop alone's."""
    alone = all_['loop alone (events recorded only)']['real_time_factor']
    return (name, f"RTF {t['real_time_factor']:.3f} (median of "
            + ', '.join(f'{x:.2f}' for x in t['runs']) + ')',
            f"{t['real_time_factor'] / alone:.2f} of the loop alone; recorded "
            f"{t['recorded']} of {t['published']}")


def _spin(executor, until, timeout: float) -> bool:
    """Spin ``executor`` until ``until()`` (True) or ``timeout`` s of wall time (False)."""
    end = time.monotonic() + timeout
    while not until():
        if time.monotonic() > end:
            return False
        executor.spin_once(timeout_sec=0.01)
    return True


def replan_once(planner: str, scale: float, window: float) -> dict:
    """The in-process bench (PID), a live ``hold_current`` x ``scale`` (re-plans both
    flights) after ``window`` s of running: the set-up's time, and the loop's steps/s
    meanwhile against the ``window`` before it; the plans made by ``planner``."""
    import psutil
    import yaml
    from rclpy.parameter import Parameter
    from std_msgs.msg import String

    from emva_ros.core.bench_config import node_parameters
    from emva_ros.tools.bench import Bench, load_settings
    folder = Path(tempfile.mkdtemp())
    params = {n: {'ros__parameters': p} for n, p in node_parameters('nodes.yaml').items()}
    params['controller']['ros__parameters']['planner'] = planner
    (folder / 'nodes.yaml').write_text(yaml.safe_dump(params))
    s = load_settings('bench.yaml')
    s.update(cycles=100000, parameters=str(folder / 'nodes.yaml'),
             logger=EVENTS_ONLY)
    (folder / 'run').mkdir()
    bench = Bench(s, folder / 'run', quiet=True)
    try:
        ctl, events = bench.nodes['controller'], []
        ctl.create_subscription(String, 'emva/controller_events',
                                lambda m: events.append(json.loads(m.data)), 10)
        bench.plant.stop_at_cycle(100000)
        _spin(bench.executor, lambda: bench.cycle() >= 1.0, 120)
        t0, n0 = time.monotonic(), bench.plant.gate.steps
        _spin(bench.executor, lambda: False, window)
        t1, n1 = time.monotonic(), bench.plant.gate.steps
        hold = ctl.ctl.settings.hold_current
        ctl.set_parameters([Parameter('hold_current', value=hold * scale)])
        applied = _spin(bench.executor, lambda: any(e['kind'] == 'applied' for e in events),
                        300)
        t2, n2 = time.monotonic(), bench.plant.gate.steps
        workers = psutil.Process().children(recursive=True)
        worker_mb = sum(w.memory_info().rss for w in workers) / 2**20
    finally:
        bench.shutdown()
    before, during = (n1 - n0) / (t1 - t0), (n2 - n1) / (t2 - t1)
    return {'applied': applied, 'set_up_s': t2 - t1, 'steps_per_s_before': before,
            'steps_per_s_during': during, 'fraction': during / before,
            'worker_mb': worker_mb}


def replan(rounds: int, window: float) -> dict:
    """``replan_once`` with the plans made in the planner's worker process (the default)
    and in a thread of the bench's process, rounds alternating (each round a new
    ``hold_current``, so that neither finds it planned); medians."""
    from emva_ros.nodes import planner
    runs: dict[str, list[dict]] = {'process': [], 'thread': []}
    for k in range(rounds):
        for mode in runs:
            runs[mode].append(replan_once(mode, 1.08 + 0.02 * k, window))
    planner.stop()
    out = {}
    for mode, rs in runs.items():
        out[mode] = {key: median_high([r[key] for r in rs]) for key in
                     ('set_up_s', 'steps_per_s_before', 'steps_per_s_during', 'fraction',
                      'worker_mb')}
        out[mode]['fraction_runs'] = [r['fraction'] for r in rs]
        out[mode]['applied'] = all(r['applied'] for r in rs)
    return out


def replan_row(r: dict, mode: str) -> tuple[str, str, str]:
    """A row of the table for a live re-plan with the plans made by ``mode``."""
    m = r['replan'][mode]
    return (f'live re-plan, plans in a {mode}', f"{m['set_up_s']:.1f} s, loop "
            f"{m['steps_per_s_during']:.0f} steps/s", f"{m['fraction']:.2f} of its speed "
            'before (runs ' + ', '.join(f'{x:.2f}' for x in m['fraction_runs']) + ')'
            + (f"; worker {m['worker_mb']:.0f} MB" if mode == 'process' else '')
            + ('' if m['applied'] else '; NOT APPLIED within 300 s'))


def print_table(r: dict) -> None:
    pp, b, pr, pc, lg, lb, mem, sw = (r[k] for k in (
        'ping_pong', 'bench', 'processes', 'plant_core', 'logger', 'logger_batched', 'memory',
        'sweep'))
    rows = [
        ('ping-pong, EventsExecutor', f"{pp['events_round_trips_per_s']:.0f} round trips/s",
         '1.00 (ceiling; median of ' + ', '.join(f'{x:.0f}' for x in pp['events_runs']) + ')'),
        ('ping-pong, SingleThreadedExecutor', f"{pp['single_threaded_round_trips_per_s']:.0f}"
         ' round trips/s',
         f"{pp['single_threaded_round_trips_per_s'] / pp['events_round_trips_per_s']:.2f}"),
        ('bench, one process, lockstep, logging', f"{b['steps_per_s']:.0f} steps/s, "
         f"RTF {b['real_time_factor']:.3f} (median)",
         f"{b['fraction_of_ping_pong']:.2f} of ceiling (median of "
         + ', '.join(f'{x:.2f}' for x in b['fraction_runs']) + '); RTF runs '
         + ', '.join(f'{x:.2f}' for x in b['real_time_factor_runs'])),
        *[topology_row(name, t, r['topologies']) for name, t in r['topologies'].items()],
        ('bench, separate processes', f"{pr['steps_per_s']:.0f} steps/s, "
         f"RTF {pr['real_time_factor']:.3f}",
         f"{pr['steps_per_s'] / pp['events_round_trips_per_s']:.2f} of ceiling"
         + (f"; killed after 20 s: {', '.join(pr['killed'])}" if pr['killed'] else '')),
        ('plant core per 100 us period', f"{pc['plant_us_per_period']:.1f} us",
         f"{pc['speedup']:.1f}x faster than solve_ivp ({pc['solve_ivp_us_per_period']:.0f} us)"),
        ('logger alone, one message each', f"{lg['messages_per_s']:.0f} msg/s",
         f"{lg['lost']} lost of {lg['sent']}"),
        ('logger alone, emva/batch of 40', f"{lb['messages_per_s']:.0f} msg/s",
         f"{lb['messages_per_s'] / lg['messages_per_s']:.2f}x one by one; {lb['lost']} lost "
         f"of {lb['sent']}"),
        ('bench peak memory', f"{mem['peak_rss_mb_short']:.0f} MB ({mem['cycles_short']} cycles)",
         f"{mem['growth_mb']:+.1f} MB at {mem['cycles_long']} cycles"),
        *[compression_row(r['compression'], k) for k in ('none', 'zstd', 'lz4')],
        ('sweep, LocalCluster, 1 worker', f"{sw['points_per_s_1']:.2f} points/s "
         f"({sw['cycles']} cycles each)", f"1.00 (baseline); worker {sw['worker_rss_mb_1']:.0f}"
         ' MB'),
        ('sweep, LocalCluster, 2 workers', f"{sw['points_per_s_2']:.2f} points/s",
         f"{sw['speedup_2_vs_1']:.2f}x of 1 worker (medians of runs "
         + ', '.join(f'{x:.2f}' for x in sw['points_per_s_2_runs']) + ' vs '
         + ', '.join(f'{x:.2f}' for x in sw['points_per_s_1_runs'])
         + f"); worker {sw['worker_rss_mb_2']:.0f} MB; "
         f"a point {sw['point_wall_s_2']:.3f} s"),
        ('study point vs bench run, same cycles', f"{sw['point_wall_s']:.2f} s vs "
         f"{sw['bench_wall_s']:.2f} s", f"a bench run costs {sw['bench_vs_point']:.1f} points"),
        replan_row(r, 'process'), replan_row(r, 'thread'),
    ]
    print(f"{r['machine']}, {r['date']}")
    for name, value, ratio in rows:
        print(f'{name:40s} {value:34s} {ratio}')


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='benchmark', description=__doc__.split('\n')[0])
    ap.add_argument('--quick', action='store_true', help='tiny sizes (smoke run)')
    ap.add_argument('--json', help='write the figures here')
    args = ap.parse_args(argv)
    res = run(args.quick)
    print_table(res)
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
