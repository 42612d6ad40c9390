"""The controllers' robustness benchmark: sixteen studies on Dask, one report.

    python -m emva_ros.tools.robustness [--out DIR] [--doc docs/robustness.md]
                                        [--scheduler ADDR] [--workers N]

Runs config/studies/nominal.yaml (each law on the nominal actuator, 600-6000 rpm),
factors.yaml (supply and an added valve force, one at a time), spread.yaml (30 drawn
actuators alone) and robustness.yaml (each law x 3000/6000 rpm x the nominal actuator and 100
drawn from the design's spread, each with a valve force of +-40 N the model lacks and the
supply at 80 %), envelope.yaml (the same grid flown with the most pull the catching coil
can give, on the true state: which points can be caught at all), stem.yaml (the stem
stiffness that sets the seating speed),
landing_goal.yaml and landing_goal_spread.yaml (how soft a landing the flight plans aim
for against how long their flights take), seating.yaml and seating_factors.yaml (closings
planned for the valve's seat too, plan_seating_goal, on the nominal actuator and off it),
through the sensors but the envelope, and knowledge.yaml (the same laws with the true
actuator as their model and/or the true state, for comparison), catch_guard.yaml (LQR
and learning with and without ``catch_guard`` on the robustness grid's conditions, its
first 30 drawn actuators) and pid_catch_guard.yaml (PID with and without its own,
``pid.catch_guard``, there), rebound_hold.yaml (every law with and without
``hold.rebound``, nominal and 12 drawn actuators), catch_floor.yaml (the closed loops
with and without ``catch_floor`` on the factors' conditions) and release_subperiod.yaml
(the plan laws released on the control tick or between ticks, nominal actuator, 3000-6000
rpm, 6 sensor seeds); 20 warm-up cycles then 10 scored;
resumes what a previous run left; writes each study's report and table under --out and
the combined page to --doc, which opens with issue 13's summary (each law at 3000 and 6000
rpm on the nominal actuator and on the robustness grid), also written beside it as
robustness_summary.md for docs/reproduction.md to quote. About half an hour on a 2-core machine.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import shutil
import sys
from pathlib import Path

from emva_ros.study.report import group_summary, markdown_table, sensitivity, table, write_report
from emva_ros.study.runner import Journal, run_study
from emva_ros.study.spec import load_study

STUDIES = ('nominal.yaml', 'factors.yaml', 'spread.yaml', 'robustness.yaml', 'envelope.yaml',
           'stem.yaml',
           'landing_goal.yaml', 'landing_goal_spread.yaml', 'seating.yaml',
           'seating_factors.yaml', 'knowledge.yaml', 'catch_guard.yaml',
           'pid_catch_guard.yaml', 'rebound_hold.yaml', 'catch_floor.yaml',
           'release_subperiod.yaml')
PAPER_GOAL = 0.23  # m/s, the seed paper's soft-landing goal
POOLED = ('actuator_seed', 'sensor.seed')  # grid names a section pools over
HEADLINE_FILE = 'robustness_summary.md'  # beside the page; docs/reproduction.md quotes it


def section(name: str, folder: Path) -> list[str]:
    """A study's tables for the combined page."""
    study = load_study(name)
    rows = Journal(folder).rows()
    frame = table(rows, study)
    first = ('controller', 'rpm', 'fault.supply_scale', 'plant.loads.disturbance_force')
    by = [n for n in first if n in study.grid] + [
        n for n in study.grid if n not in first and n not in POOLED]
    g = group_summary(frame, by)
    late = int(frame['timing_problem'].notna().sum())
    lines = [f'## {study.name}: {study.source.split("/")[-1]}', '',
             f'{len(frame)} points, {study.cycles} scored cycles each after '
             f'{study.warmup_cycles} of warm-up; fixed: '
             f'{", ".join(f"{k} = {v}" for k, v in study.fixed.items()) or "none"}; varied: '
             f'{", ".join(study.varied)}. {late} points ask for a valve timing their law\'s '
             'planned flights cannot meet (`timing_problem`).', '']
    lines += markdown_table(g, list(g.columns)) + ['']
    ranking = sensitivity(frame, study)
    if len(study.varied) > 2:
        lines += ['Sensitivity of the points\' p95 landing / seating speed (|Spearman rho| '
                  'for numbers, eta for categories):', '']
        lines += [f'- {n}: ' + ', '.join(f'{k.split("_")[0]} {v:.2f}' for k, v in s.items()
                                         if v is not None) for n, s in ranking] + ['']
    return lines


def envelope_lines(robust: Path, envelope: Path) -> list[str]:
    """The robustness grid's failed catches split by whether the point is caught at all
    by the most pull the catching coil can give (study envelope: same grid, same draws)."""
    beyond = {(r['rpm'], r['actuator_seed']) for r in Journal(envelope).rows().values()
              if r['failed_catches']}
    counts: dict[tuple[str, float], list[int]] = {}
    for r in Journal(robust).rows().values():
        c = counts.setdefault((r['controller'], r['rpm']), [0, 0, 0])
        c[0] += r['failed_catches'] or 0
        c[1] += (r['failed_catches'] or 0) if (r['rpm'], r['actuator_seed']) in beyond else 0
        c[2] += r['events'] or 0
    lines = ['The robustness grid against its envelope: at the points where even the '
             'envelope\'s open loop fails a catch, no law can catch by pulling harder or '
             'sooner.', '', '| controller | rpm | points beyond the envelope | failed '
             'catches | of them beyond the envelope | within it |', '|---|---|---|---|---|---|']
    for (law, rpm), (failed, out, events) in sorted(counts.items()):
        n = sum(1 for k in beyond if k[0] == rpm)
        lines.append(f'| {law} | {rpm:.0f} | {n} | {failed}/{events} | {out} | '
                     f'{failed - out} |')
    return lines + ['']


HEADLINE_CASES = (('nominal', 'nominal actuator'),
                  ('robustness', '101 actuators, +-40 N, supply 80 %'))
HEADLINE_COLUMNS = ('controller', 'rpm', 'actuators', 'points', 'landing median',
                    'landing p95', 'landing max', 'seating p95', '5-95 % p95 [ms]',
                    'timing p95 [deg]', 'energy [J/cycle]', 'failed catches')


def headline_lines(out: Path, rpms: tuple[float, ...] = (3000.0, 6000.0)) -> list[str]:
    """Issue 13's summary table from the ``nominal`` and ``robustness`` study folders under
    ``out``: each law at ``rpms`` on the nominal actuator and on the grid (drawn actuators,
    an unmodelled valve force, supply sag), through the sensors, after 20 warm-up cycles."""
    import pandas as pd
    rows = []
    for name, case in HEADLINE_CASES:
        rows += [{**r, 'actuators': case} for r in Journal(out / name).rows().values()
                 if r.get('rpm') in rpms]
    if not rows:
        return []
    order = {case: i for i, (_, case) in enumerate(HEADLINE_CASES)}
    g = group_summary(pd.DataFrame(rows), ['controller', 'rpm', 'actuators'])
    g = g.sort_values(['controller', 'rpm', 'actuators'],
                      key=lambda c: c.map(order) if c.name == 'actuators' else c)
    return ['## Summary: each law on the nominal actuator and on the grid', '',
            'From the `nominal` and `robustness` studies of docs/robustness.md, through the '
            'sensors (position and coil currents, the observer), 10 scored cycles after 20 '
            'of warm-up (what `learning` learns in). Speeds in m/s, each column over the '
            'points as on the page (p95: of the points\' p95; timing: |error|, counting the '
            'transitions that failed or flew too slowly for the event). The seed paper\'s '
            f'goal is a landing at or below {PAPER_GOAL} m/s; the open loop is the '
            'uncontrolled baseline.', '',
            *markdown_table(g, [c for c in HEADLINE_COLUMNS if c in g]), '']


def main(argv: list[str] | None = None) -> int:
    from emva_ros.tools.bench import isolate_dds
    ap = argparse.ArgumentParser(prog='robustness', description=__doc__.split('\n')[0])
    ap.add_argument('--out', default='runs/studies', help='study folders go here')
    ap.add_argument('--doc', default='docs/robustness.md', help='the combined page')
    ap.add_argument('--scheduler', help='a Dask scheduler address (default: LocalCluster)')
    ap.add_argument('--workers', type=int, help='LocalCluster workers (default: per core)')
    args = ap.parse_args(argv if argv is not None else sys.argv[1:])
    isolate_dds()
    started = datetime.datetime.now()
    lines = ['# Robustness of the flight laws (issue 13 benchmark)', '',
             'Generated by `python -m emva_ros.tools.robustness` (the studies in '
             '`config/studies/`, run on Dask) on '
             f'{platform.node()}, {os.cpu_count()} cores, {started:%Y-%m-%d}. Every figure '
             'comes from the valve events as the bench scores them (msg_docs/'
             'valve_events.md): a landing or seating speed is the approach speed at first '
             'contact, a re-contact speed that of the hardest later contact of the hold '
             '(its bounces), an unsettled transition one whose armature never came to rest '
             'on its face before the next; a failed catch is an event that did not land on '
             'its face the way the definition says. The seed paper\'s goal is a landing '
             f'at or below {PAPER_GOAL} m/s; the open loop is the uncontrolled baseline.', '']
    doc = Path(args.doc)
    sections: list[str] = []
    for name in STUDIES:
        study = load_study(name)
        folder = Path(args.out) / study.name
        ran, total = run_study(study, folder, args.scheduler, args.workers)
        report = write_report(Journal(folder).rows(), study, folder)
        print(f'{study.name}: {ran} points run now of {total}; {report}')
        sections += section(name, folder)
        if name == 'envelope.yaml':
            sections += envelope_lines(Path(args.out) / 'robustness', folder)
        hist = folder / 'histograms.png'
        if hist.exists():
            target = doc.parent / f'robustness_{study.name}.png'
            doc.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(hist, target)
            sections += [f'![{study.name}]({target.name})', '']
    headline = headline_lines(Path(args.out))
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text('\n'.join(lines + headline + sections) + '\n')
    (doc.parent / HEADLINE_FILE).write_text('\n'.join(headline) + '\n')
    print(f'written: {doc}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
