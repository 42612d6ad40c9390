"""sweep: run a study (many bench runs) on Dask and write its table, figures and report.

    ros2 run emva_ros sweep STUDY.yaml [--out DIR] [--scheduler tcp://HOST:8786]
                                       [--workers N] [--quiet] [--check]

STUDY is a study file (bare names look in share/emva_ros/config/studies/); it is checked
before anything runs. With no --scheduler an embedded Dask LocalCluster (one worker per
core, on 127.0.0.1) runs the points; with one, that cluster does. Each finished point is
kept at once in <out>/points.jsonl: an interrupted study loses nothing finished and the same
command resumes it. Exit 0 when done, 2 for a bad study file, 130/143 on Ctrl-C/SIGTERM
(what finished is kept and reported).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from emva_ros.stop import StopSignals, Stopped
from emva_ros.study.spec import StudyError, load_study

def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog='sweep', description=__doc__.split('\n')[0])
    ap.add_argument('study', help='study file (YAML)')
    ap.add_argument('--out', help='results folder (default runs/studies/<study name>)')
    ap.add_argument('--scheduler', help='address of a running Dask scheduler '
                    '(default: an embedded LocalCluster on 127.0.0.1)')
    ap.add_argument('--workers', type=int, help='LocalCluster worker processes '
                    '(default: one per core)')
    ap.add_argument('--quiet', action='store_true', help='no progress bar')
    ap.add_argument('--check', action='store_true', help='check the study file, print its '
                    'points count and exit')
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    from emva_ros.tools.bench import isolate_dds
    args = parse_args(argv if argv is not None else sys.argv[1:])
    try:
        study = load_study(args.study)
    except StudyError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    if args.workers is not None and args.workers < 1:
        print('error: --workers: expected a whole number >= 1', file=sys.stderr)
        return 2
    if args.check:
        print(f'{study.source}: {study.size()} points, varied: {", ".join(study.varied)}')
        return 0
    isolate_dds()  # mode nodes: every point's bench on loopback
    folder = Path(args.out or Path('runs') / 'studies' / study.name)
    from emva_ros.study.report import write_report
    from emva_ros.study.runner import Journal, StudyMismatch, run_study
    from tqdm import tqdm
    before = len(Journal(folder).rows()) if (folder / 'study.json').exists() else 0
    bar = tqdm(total=study.size(), initial=before, unit='point', disable=args.quiet,
               file=sys.stderr, dynamic_ncols=True, mininterval=0.5)
    errors = 0

    def on_point(row: dict[str, Any], done: int, total: int) -> None:
        nonlocal errors
        errors += row.get('error') is not None
        bar.update(1)
        if errors:
            bar.set_postfix(errors=errors)
    t0 = time.monotonic()
    with StopSignals(interrupt=True) as stop:  # Dask blocks: a signal raises Stopped
        try:
            ran, _ = run_study(study, folder, args.scheduler, args.workers, on_point)
        except StudyMismatch as exc:
            bar.close()
            print(f'error: {exc}', file=sys.stderr)
            return 2
        except Stopped:
            ran = bar.n - before
        finally:
            bar.close()
    code = stop.exit_code
    rows = Journal(folder).rows()
    report = write_report(rows, study, folder)
    wall = time.monotonic() - t0
    state = 'interrupted: ' if code else ''
    print(f'{state}{len(rows)}/{study.size()} points ({ran} run now in {wall:.1f} s, '
          f'{errors} raised)\ntable: {folder / "results.parquet"} (and results.csv)\n'
          f'report: {report}', file=sys.stderr if code else sys.stdout)
    if code:
        print('the same command resumes the study', file=sys.stderr)
    return code


if __name__ == '__main__':
    raise SystemExit(main())
