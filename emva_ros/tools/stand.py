"""stand: the test stand as ROS users start it, four node processes from one command.

    ros2 run emva_ros stand [--controller NAME] [--rpm N] [--out DIR] [--params FILE]
                            [--plant FILE] [--real-time-factor F]

What `ros2 launch emva_ros emva.launch.py` does with a ROS install (the launch file is in
share/emva_ros/launch/), for machines that install from the package index, where
`ros2 launch` does not exist: it starts plant, reference, controller and logger as
separate processes with the shared parameter file (config/nodes.yaml) and the arguments,
prefixes each line of their output with the node's name, forwards SIGINT/SIGTERM to all of
them and waits; if a node dies, it says which and with what status, stops the others and
exits 1. Runs until stopped (the plant runs on, in lockstep); a stop by signal exits 130 /
143 with the bag closed. DDS on loopback with a domain of its own unless both are set.
"""
from __future__ import annotations

import argparse
import datetime
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from emva_ros.core.controller import CONTROLLER_TYPE
from emva_ros.stop import StopSignals, stop_process
from emva_ros.tools.bench import isolate_dds
from emva_ros.tools.ros2run import resolve

NODES = ('logger', 'plant', 'reference', 'controller')


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog='stand', description=__doc__.split('\n')[0])
    ap.add_argument('--controller', choices=CONTROLLER_TYPE.choices + ('external',),
                    default='pid', help="a flight law, or 'external': start no controller "
                    '(yours answers; msg_docs/controller_interface.md)')
    ap.add_argument('--rpm', type=float, default=3000.0)
    ap.add_argument('--out', default='runs', help='the bag goes to <out>/<date_time>/')
    ap.add_argument('--params', default='nodes.yaml', help='the nodes\' parameter file')
    ap.add_argument('--plant', default='paper.yaml', help='the actuator design (plant file)')
    ap.add_argument('--real-time-factor', type=float, default=1.0, dest='real_time_factor')
    return ap.parse_args(argv)


def commands(args: argparse.Namespace, bag_dir: Path) -> dict[str, list[str]]:
    """Each node's command line: its executable, the shared params file, its arguments."""
    from emva_ros.core.params import resolve_config
    params = str(resolve_config(args.params))
    own = {'plant': {'config': args.plant, 'real_time_factor': args.real_time_factor},
           'reference': {'config': args.plant, 'rpm': args.rpm},
           'controller': {'config': args.plant, 'controller_type': args.controller},
           'logger': {'output_dir': str(bag_dir.parent), 'bag_name': bag_dir.name}}
    nodes = [n for n in NODES if n != 'controller' or args.controller != 'external']
    return {n: [str(resolve('emva_ros', n)), '--ros-args', '--params-file', params]
            + [a for k, v in own[n].items() for a in ('-p', f'{k}:={v}')] for n in nodes}


def relay(name: str, stream, out) -> None:
    """Copy a node's output line by line, each prefixed with its name."""
    for line in iter(stream.readline, b''):
        out.write(f'[{name}] {line.decode(errors="replace")}')
        out.flush()


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv if argv is not None else sys.argv[1:])
    isolate_dds()
    run = Path(args.out) / datetime.datetime.now().strftime('%Y%m%d_%H%M%S')
    bag = run / 'bag'
    started = [n for n in NODES if n != 'controller' or args.controller != 'external']
    print(f'stand: {", ".join(started)} (ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}); '
          f'bag: {bag}; Ctrl-C to stop', file=sys.stderr, flush=True)
    procs: dict[str, subprocess.Popen] = {}
    failed: list[str] = []
    with StopSignals() as stop:
        for name, cmd in commands(args, bag).items():
            # a session of its own: a terminal's Ctrl-C reaches the stand alone, which
            # forwards it once (a second signal would stop a node at once)
            procs[name] = subprocess.Popen(cmd, stdout=subprocess.PIPE,
                                           stderr=subprocess.STDOUT, start_new_session=True)
            threading.Thread(target=relay, args=(name, procs[name].stdout, sys.stderr),
                             daemon=True).start()
        while not stop.requested and not failed:
            time.sleep(0.1)
            failed = [n for n, p in procs.items() if p.poll() is not None]
        for name in failed:
            print(f'stand: {name} exited with status {procs[name].returncode}; stopping '
                  'the others', file=sys.stderr, flush=True)
        sig = stop.signum or signal.SIGINT
        for name in reversed(NODES):  # the logger last: it records the others' last words
            if name in procs and not stop_process(procs[name], 15.0, sig):
                print(f'stand: {name} did not stop in 15 s; killed', file=sys.stderr)
    bad = [n for n, p in procs.items() if p.returncode not in (0, 128 + sig)]
    if failed or bad:
        print(f'stand: node(s) failed: {", ".join(sorted(set(failed) | set(bad)))}',
              file=sys.stderr)
        return 1
    print(f'stand: stopped; bag: {bag}', file=sys.stderr)
    return stop.exit_code


if __name__ == '__main__':
    raise SystemExit(main())
