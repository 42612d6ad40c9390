"""Studies: the study file's checks, a point's figures, and sweeps on real Dask clusters
(an embedded LocalCluster, and a `dask scheduler` with two `dask worker` processes on
127.0.0.1): same table either way, a killed worker, an interrupted study resumed."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from emva_ros.study.point import figures
from emva_ros.study.report import table
from emva_ros.study.runner import Journal, run_study
from emva_ros.study.spec import FIGURES, StudyError, load_study, parse_study

BIN = Path(sys.executable).parent
SWEEP = [sys.executable, '-m', 'emva_ros.tools.sweep']
SMALL = {  # 20 points, one engine cycle each
    'study': 'small', 'cycles': 1, 'seed': 3,
    'grid': {'controller': ['pid', 'lqr'], 'actuator_seed': {'range': [-1, 4]}},
    'random': {'samples': 2, 'plant.loads.disturbance_force': {'uniform': [-40.0, 40.0]}},
}


def write(tmp_path: Path, body: dict, name: str = 'study.yaml') -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(body))
    return path


@pytest.mark.parametrize('change, key, words', [
    ({'grid': {'pid.bandwith': [50.0]}}, 'grid.pid.bandwith', 'did you mean pid.bandwidth'),
    ({'grid': {'rpm': []}}, 'grid.rpm', 'empty'),
    ({'grid': {'rpm': ['fast']}}, 'grid.rpm', 'expected a number'),
    ({'grid': {'rpm': [50.0]}}, 'grid.rpm', 'outside'),
    ({'random': {'plant.loads.disturbance_force': {'uniform': [40, -40]}}},
     'random.plant.loads.disturbance_force', 'empty range'),
    ({'set': {'controller': 'bogus'}}, 'set.controller', 'not one of'),
    ({'set': {'design.mechanics.k_x': 1.0}}, 'set.design.mechanics.k_x', 'unknown parameter'),
    ({'cycle': 3}, 'cycle', 'unknown key'),
    ({'cycles': 0}, 'cycles', 'whole number'),
    ({'mode': 'nodes'}, 'plant.loads.disturbance_force', 'mode offline'),
])
def test_bad_study_is_refused_naming_file_and_key(tmp_path, change, key, words):
    body = {**SMALL, **change}
    path = write(tmp_path, body)
    with pytest.raises(StudyError) as err:
        load_study(path)
    assert err.value.key == key and words in err.value.reason
    assert str(err.value).startswith(str(path))


def test_bad_study_gets_one_line_from_the_executable(tmp_path):
    path = write(tmp_path, {**SMALL, 'grid': {'rpm': []}})
    done = subprocess.run([*SWEEP, str(path), '--out', str(tmp_path / 'out')],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f'error: {path}: grid.rpm: empty: a grid axis needs at least one value']
    assert not (tmp_path / 'out').exists()


def test_points_are_the_grid_times_the_draws_and_reproducible():
    study = parse_study(SMALL)
    points = study.points()
    assert study.size() == len(points) == 20
    assert [p['point'] for p in points] == list(range(20))
    assert {(p['controller'], p['actuator_seed']) for p in points} == {
        (c, s) for c in ('pid', 'lqr') for s in range(-1, 4)}
    forces = [p['plant.loads.disturbance_force'] for p in points]
    assert all(-40.0 <= f <= 40.0 for f in forces) and len(set(forces)) == 10
    # paired: each law meets the same draws for the same actuator and sample
    pid, lqr = ([f for p, f in zip(points, forces) if p['controller'] == c]
                for c in ('pid', 'lqr'))
    assert pid == lqr and len(set(pid)) == 10
    assert parse_study(SMALL).points() == points  # same file and seed: same points
    assert parse_study({**SMALL, 'seed': 4}).points() != points
    # paired across a controller's gains and sensing too, not across the plant's inputs
    by = {'pid.bandwidth': [40.0, 60.0], 'sensing': ['sensors', 'oracle']}
    for name, values in by.items():
        grid = parse_study({**SMALL, 'grid': {**SMALL['grid'], name: values}}).points()
        a, b = ([p['plant.loads.disturbance_force'] for p in grid if p[name] == v]
                for v in values)
        assert a == b and len(set(a)) == 10
    grid = parse_study({**SMALL, 'grid': {**SMALL['grid'], 'rpm': [3000.0, 6000.0]}}).points()
    slow, fast = ([p['plant.loads.disturbance_force'] for p in grid if p['rpm'] == r]
                  for r in (3000.0, 6000.0))
    assert slow != fast


def test_shipped_studies_load():
    from emva_ros.tools.robustness import STUDIES
    for name in (*STUDIES, 'design.yaml'):
        study = load_study(name)
        assert study.size() > 1
    robust = load_study('robustness.yaml')
    assert robust.size() >= 5 * 2 * 101  # laws x speeds x (nominal + 100 drawn actuators)


def test_a_point_with_the_oracle_model_plans_on_the_actuator_on_the_stand():
    """model: oracle gives the controller the stand's actuator (the seed's instance with
    its plant.* changes) as its model, as the controller node's model parameter does;
    the default keeps the design's nominal actuator. The plans differ accordingly."""
    from emva_ros.core.controller import ValveController
    from emva_ros.study.point import PointSetup
    body = {'study': 'k', 'cycles': 1, 'grid': {'model': ['nominal', 'oracle']},
            'set': {'actuator_seed': 3, 'plant.loads.disturbance_force': 40.0}}
    study = parse_study(body)
    nominal, oracle = (PointSetup(study, p) for p in study.points())
    assert nominal.model() == nominal.design.nominal != nominal.truth()
    assert oracle.model() == oracle.truth()
    assert oracle.model().loads.disturbance_force == 40.0
    plans = [ValveController(s.model(), law='pid').law.plan(+1) for s in (nominal, oracle)]
    assert plans[0].table != plans[1].table
    with pytest.raises(StudyError) as err:
        parse_study({**body, 'grid': {'model': ['exact']}})
    assert err.value.key == 'grid.model' and 'not one of' in err.value.reason


def event(cycle, landing, seating=None, missed=False, timing=1.0, bounce=0.0, rebound=0.0,
          settled=True):
    return {'cycle': cycle, 'kind': 'opening', 'landing_velocity': landing,
            'seating_velocity': seating, 'transition_time': 3e-3, 'timing_error_deg': timing,
            'energy': 1.0, 'missed': missed, 'face_bounces': 0, 'seat_bounces': 1,
            'face_bounce_height': bounce, 'face_bounce_velocity': rebound,
            'settled': settled and not missed}


def test_figures_skip_the_warmup_and_count_every_failure():
    events = [event(5, 2.0, missed=True), event(6, 0.1), event(6, 0.3, 0.2),
              event(7, None, missed=True, timing=-4.0)]
    f = figures(events, warmup=1, cycles=2, keep=FIGURES)
    assert f['events'] == 3 and f['failed_catches'] == 1  # the warm-up's miss not scored
    assert f['landing_max_m_s'] == 0.3 and f['landing_median_m_s'] == pytest.approx(0.2)
    assert f['seating_max_m_s'] == 0.2
    assert f['timing_max_deg'] == 4.0  # |timing error|
    assert f['energy_per_cycle_j'] == 1.5 and f['seat_bounces'] == 3


def test_a_chattering_hold_shows_in_the_bounce_height_not_only_the_count():
    """One bounce per event either way; the hold that chatters 0.4 mm off its face is told
    apart by the events' face bounce height (p95, in mm)."""
    quiet = [event(k, 0.1, bounce=2e-5) for k in range(20)]
    chatter = [event(k, 0.1, bounce=4e-4 if k % 2 else 2e-5) for k in range(20)]
    f = [figures(e, warmup=0, cycles=20, keep=FIGURES) for e in (quiet, chatter)]
    assert f[0]['face_bounces'] == f[1]['face_bounces']
    assert f[0]['face_bounce_p95_mm'] == pytest.approx(0.02)
    assert f[1]['face_bounce_p95_mm'] == pytest.approx(0.4)


def test_figures_keep_the_re_contacts_and_the_holds_that_never_rest():
    """Soft landings whose holds rebound and hit back harder: the re-contact speed (p95
    and max) and the caught transitions that never came to rest are a point's figures;
    a failed catch is not counted unsettled as well."""
    events = [event(k, 0.1, rebound=0.6 if k == 3 else 0.05, settled=k % 4 != 1)
              for k in range(8)] + [event(8, None, missed=True)]
    f = figures(events, warmup=0, cycles=9, keep=FIGURES)
    assert f['landing_max_m_s'] == 0.1 and f['face_bounce_velocity_max_m_s'] == 0.6
    assert f['face_bounce_velocity_p95_m_s'] > 0.3
    assert f['unsettled'] == 2 and f['failed_catches'] == 1


def test_a_point_that_raises_is_recorded_and_the_study_goes_on(tmp_path):
    body = {**SMALL, 'grid': {'controller': ['pid'], 'design.mechanics.preload_force':
                              [400.0, 100.0]}, 'random': {}}  # 100 N: springs go slack
    study = parse_study(body)
    ran, total = run_study(study, tmp_path, workers=1)
    rows = Journal(tmp_path).rows()
    assert ran == total == 2 and sorted(rows) == [0, 1]
    assert rows[0]['error'] is None and rows[0]['events'] > 0
    assert 'preload_force' in rows[1]['error'] and rows[1]['landing_max_m_s'] is None


@pytest.fixture(scope='module')
def dask_cluster(tmp_path_factory):
    """A real Dask scheduler and two single-threaded workers on 127.0.0.1 (no dashboard
    beyond loopback), each in its own process group; stopped after the module."""
    d = tmp_path_factory.mktemp('dask')
    sched_file = d / 'scheduler.json'
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON='False')
    procs = [subprocess.Popen(
        [BIN / 'dask', 'scheduler', '--host', '127.0.0.1', '--port', '0',
         '--dashboard-address', '127.0.0.1:0', '--scheduler-file', sched_file],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
        env=env)]
    end = time.monotonic() + 30
    while not sched_file.exists() and time.monotonic() < end:
        time.sleep(0.1)
    assert sched_file.exists(), 'dask scheduler did not start'
    address = json.loads(sched_file.read_text())['address']
    assert address.startswith('tcp://127.0.0.1:')
    workers = [subprocess.Popen(
        [BIN / 'dask', 'worker', address, '--host', '127.0.0.1', '--nthreads', '1',
         '--nworkers', '1', '--dashboard-address', '127.0.0.1:0', '--name', f'w{i}'],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
        env=env) for i in range(2)]
    procs += workers
    from distributed import Client
    with Client(address, timeout=30) as c:
        c.wait_for_workers(2, timeout=60)
    yield address, workers
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def compare(a, b):
    """The two tables equal point for point (all but the wall time)."""
    ta = a.drop(columns=['wall_s'])
    tb = b.drop(columns=['wall_s'])
    assert list(ta.columns) == list(tb.columns)
    assert ta.equals(tb), (ta.compare(tb) if ta.shape == tb.shape else 'shapes differ')


def journal_rows(folder: Path) -> list[int]:
    path = folder / 'points.jsonl'
    if not path.exists():
        return []
    return [json.loads(line)['point'] for line in path.read_text().splitlines() if line]


def wait_rows(folder: Path, n: int, proc, timeout: float = 90.0) -> None:
    end = time.monotonic() + timeout
    while len(journal_rows(folder)) < n:
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        assert time.monotonic() < end, f'fewer than {n} points after {timeout} s'
        time.sleep(0.05)


def test_scheduler_and_local_cluster_give_the_same_table(tmp_path, dask_cluster, launch):
    import pandas as pd
    address, _ = dask_cluster
    path = write(tmp_path, SMALL)
    remote = launch([*SWEEP, path, '--out', tmp_path / 'remote', '--scheduler', address,
                     '--quiet'])
    out, err = remote.communicate(timeout=100)
    assert remote.returncode == 0, err[-2000:]
    assert '20/20 points (20 run now' in out.decode()
    local = launch([*SWEEP, path, '--out', tmp_path / 'local', '--workers', '2', '--quiet'])
    out, err = local.communicate(timeout=100)
    assert local.returncode == 0, err[-2000:]
    a = pd.read_parquet(tmp_path / 'remote' / 'results.parquet')
    b = pd.read_parquet(tmp_path / 'local' / 'results.parquet')
    assert len(a) == 20 and a['error'].isna().all() and (a['events'] > 0).all()
    compare(a, b)
    assert pd.read_csv(tmp_path / 'local' / 'results.csv').shape == b.shape
    assert (tmp_path / 'local' / 'report.md').read_text().startswith('# Study small')


def test_a_killed_worker_loses_no_point_and_repeats_none(tmp_path, dask_cluster, launch):
    address, workers = dask_cluster
    path = write(tmp_path, {**SMALL, 'cycles': 2})
    proc = launch([*SWEEP, path, '--out', tmp_path / 'out', '--scheduler', address,
                   '--quiet'])
    wait_rows(tmp_path / 'out', 3, proc)
    os.killpg(workers[1].pid, signal.SIGKILL)  # the worker and its nanny, mid-study
    out, err = proc.communicate(timeout=100)
    assert proc.returncode == 0, err[-2000:]
    points = journal_rows(tmp_path / 'out')
    assert sorted(points) == list(range(20))  # every point exactly once
    rows = Journal(tmp_path / 'out').rows()
    assert all(r['error'] is None for r in rows.values())


def test_an_interrupted_study_resumes_with_only_the_missing_points(tmp_path, launch):
    import pandas as pd
    path = write(tmp_path, {**SMALL, 'cycles': 2})
    folder = tmp_path / 'out'
    first = launch([*SWEEP, path, '--out', folder, '--workers', '1', '--quiet'])
    wait_rows(folder, 4, first, timeout=100)
    first.send_signal(signal.SIGINT)
    _, err = first.communicate(timeout=60)
    assert first.returncode == 130, err[-2000:]
    kept = journal_rows(folder)
    assert 4 <= len(kept) < 20 and len(set(kept)) == len(kept)
    assert 'interrupted' in err.decode()
    second = launch([*SWEEP, path, '--out', folder, '--workers', '2', '--quiet'])
    out, err = second.communicate(timeout=100)
    assert second.returncode == 0, err[-2000:]
    assert f'({20 - len(kept)} run now' in out.decode()
    assert sorted(journal_rows(folder)) == list(range(20))
    t = pd.read_parquet(folder / 'results.parquet')
    assert list(t['point']) == list(range(20))
    study = load_study(path)
    compare(t, table(Journal(folder).rows(), study))


def test_results_of_another_study_are_not_mixed_in(tmp_path):
    folder = tmp_path / 'out'
    Journal(folder).open_for(parse_study(SMALL))
    done = subprocess.run([*SWEEP, str(write(tmp_path, {**SMALL, 'seed': 9})), '--out',
                           str(folder), '--quiet'], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and 'holds results of another study' in done.stderr


def test_results_of_other_code_are_not_resumed(tmp_path, monkeypatch):
    """A folder of this study run by other sources or configuration is refused (its
    points would mix two versions of the bench); the same code resumes it."""
    from emva_ros.study import runner
    folder, study = tmp_path / 'out', parse_study(SMALL)
    Journal(folder).open_for(study)
    Journal(folder).open_for(study)  # the same code: resumable
    monkeypatch.setattr(runner, 'code_digest', lambda s: '0123456789abcdef')
    with pytest.raises(runner.StudyMismatch, match='other code or configuration'):
        Journal(folder).open_for(study)


def test_mode_nodes_runs_the_ros_bench_and_scores_it_like_offline(tmp_path):
    """Each point a bench process in a ROS domain of its own (loopback); a controller
    parameter reaches its node. The open loop does not read the sensors, so both modes
    fly it alike; the feedback laws differ by the sensor noise's draws only."""
    body = {'study': 'modes', 'cycles': 2, 'grid': {'controller': ['pid', 'open_loop']},
            'set': {'pid.bandwidth': 50.0}}
    rows = {}
    for mode in ('nodes', 'offline'):
        study = parse_study({**body, 'mode': mode})
        run_study(study, tmp_path / mode, workers=2)
        rows[mode] = Journal(tmp_path / mode).rows()
    for mode, r in rows.items():
        assert all(row['error'] is None and row['events'] == 4 for row in r.values()), r
        assert r[0]['failed_catches'] == 0 and r[0]['landing_max_m_s'] < 0.3  # pid, soft
    assert rows['nodes'][1]['landing_max_m_s'] == pytest.approx(
        rows['offline'][1]['landing_max_m_s'], rel=0.01)


def journal(folder, rows):
    """A study folder whose journal holds ``rows`` as its points (0, 1, ...)."""
    folder.mkdir()
    (folder / 'points.jsonl').write_text(
        ''.join(json.dumps({'point': i, **r}) + '\n' for i, r in enumerate(rows)))
    return folder


def test_the_envelope_splits_the_grids_failed_catches_by_what_can_be_caught(tmp_path):
    """docs/robustness.md's envelope table: a law's failed catches at the points where the
    envelope's open loop also fails one are beyond the envelope, the rest within it."""
    from emva_ros.tools.robustness import envelope_lines
    envelope = journal(tmp_path / 'envelope', [
        {'rpm': 3000.0, 'actuator_seed': 0, 'failed_catches': 11, 'events': 21},
        {'rpm': 3000.0, 'actuator_seed': 1, 'failed_catches': 0, 'events': 21}])
    robust = journal(tmp_path / 'robustness', [
        {'controller': 'lqr', 'rpm': 3000.0, 'actuator_seed': 0, 'failed_catches': 12,
         'events': 21},
        {'controller': 'lqr', 'rpm': 3000.0, 'actuator_seed': 1, 'failed_catches': 2,
         'events': 21}])
    rows = [line for line in envelope_lines(robust, envelope) if line.startswith('| lqr')]
    assert rows == ['| lqr | 3000 | 1 | 14/42 | 12 | 2 |']


def test_the_summary_table_puts_each_law_on_the_nominal_actuator_beside_the_grid(tmp_path):
    """docs/robustness.md's summary (quoted in docs/reproduction.md): per law and speed, the
    nominal study's point beside the robustness grid's points, pooled over the actuators;
    other speeds left out."""
    from emva_ros.tools.reproduce import robustness_section
    from emva_ros.tools.robustness import HEADLINE_FILE, headline_lines

    def point(law, rpm, landing, failed):
        return {'controller': law, 'rpm': rpm, 'landing_median_m_s': landing,
                'landing_p95_m_s': landing, 'landing_max_m_s': landing,
                'failed_catches': failed, 'events': 20, 'error': None}
    for name, rows in (('nominal', [point('pid', 3000.0, 0.2, 0), point('pid', 600.0, 9, 9)]),
                       ('robustness', [point('pid', 3000.0, 0.5, 1),
                                       point('pid', 3000.0, 1.5, 3)])):
        journal(tmp_path / name, rows)
    table = [line for line in headline_lines(tmp_path) if line.startswith('| pid')]
    assert [c.split(' | ')[:4] for c in table] == [
        ['| pid', '3000', 'nominal actuator', '1'],
        ['| pid', '3000', '101 actuators, +-40 N, supply 80 %', '2']]
    assert ' | 0/20' in table[0] and ' | 4/40' in table[1] and '| 1.5 |' in table[1]
    assert 'Not generated yet' in '\n'.join(robustness_section(tmp_path))
    (tmp_path / HEADLINE_FILE).write_text('\n'.join(headline_lines(tmp_path)))
    assert table[1] in robustness_section(tmp_path)
