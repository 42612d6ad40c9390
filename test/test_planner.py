"""The controller node's planner: flight plans made in a worker process are the plans made
here, a refusal's reason comes back, and a worker that dies loses nothing."""
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from emva_ros.core.actuator import describe
from emva_ros.core.controller import ControllerSettings, ValveController
from emva_ros.core.laws import LAW_CLASSES
from emva_ros.core.spread import load_design
from emva_ros.nodes import planner
from emva_ros.nodes.planner import Planner

PAPER = load_design('paper.yaml').nominal


def law_of(name: str, **settings):
    """An unprepared law of ``name`` on the paper's actuator, its settings as a
    controller completes them."""
    s = ControllerSettings(**settings).for_actuator(describe(PAPER))
    return LAW_CLASSES[name](PAPER, s, 1e-4)


def same_setup(a: dict, b: dict) -> bool:
    """Two ``FlightLaw.setup()`` results hold the same plans and maps, to the bit."""
    if (a['plans'].keys() != b['plans'].keys()
            or a['supply_maps'].keys() != b['supply_maps'].keys()):
        return False
    plans = all(a['plans'][k].table == b['plans'][k].table
                and a['plans'][k].flux == b['plans'][k].flux for k in a['plans'])
    maps = all(np.array_equal(x, y) for k in a['supply_maps']
               for x, y in zip(a['supply_maps'][k], b['supply_maps'][k]))
    return plans and maps


@pytest.mark.timeout(240)
def test_plans_made_by_the_worker_are_the_plans_made_here():
    there, here = law_of('pid'), law_of('pid')
    Planner('process').prepare(there)
    here.prepare()
    assert there.plans and same_setup(there.setup(), here.setup())
    # a law of the same settings is served from the worker's caches: it flies the same
    lqr = law_of('lqr')
    Planner('process').prepare(lqr)
    assert same_setup(lqr.setup(), here.setup())
    assert ValveController(PAPER, law=lqr).law is lqr


@pytest.mark.timeout(240)
def test_a_set_up_the_law_refuses_gives_its_reason_here():
    law = law_of('pid', plan_max_time=1e-3)
    with pytest.raises(ValueError, match='no flux profile catches the armature within '
                       'plan_max_time = 0.001 s'):
        Planner('process').prepare(law)


@pytest.mark.timeout(240)
def test_a_worker_that_dies_in_a_set_up_is_replaced_and_the_plan_made_here():
    """The worker killed (SIGKILL) while it plans: the waiting caller plans here instead,
    says so, and the next set-up starts a new worker."""
    warnings: list[str] = []
    fresh = {'hold_current': 1.07 * describe(PAPER).hold_current}  # planned by no worker yet
    law = law_of('pid', **fresh)
    done = threading.Event()
    failed: list[BaseException] = []

    def prepare() -> None:
        try:
            Planner('process', warn=warnings.append).prepare(law)
        except BaseException as exc:  # noqa: BLE001 - reported below
            failed.append(exc)
        done.set()
    first = planner._worker()
    threading.Thread(target=prepare, daemon=True).start()
    deadline = time.monotonic() + 60
    while not multiprocessing.active_children() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # the task is in the worker's hands (it takes seconds)
    assert not done.is_set(), 'the set-up ended before the kill'
    for child in multiprocessing.active_children():
        os.kill(child.pid, signal.SIGKILL)
    assert done.wait(200) and not failed
    assert len(warnings) == 1 and 'the planning process ended' in warnings[0]
    here = law_of('pid', **fresh)
    here.prepare()
    assert same_setup(law.setup(), here.setup())
    assert planner._worker() is not first  # a new worker for the next set-up
    again = law_of('feedforward', **fresh)
    Planner('process', warn=warnings.append).prepare(again)
    assert len(warnings) == 1 and same_setup(again.setup(), here.setup())


ORPHAN = """
import multiprocessing, sys, time
from emva_ros.core.actuator import describe
from emva_ros.core.controller import ControllerSettings
from emva_ros.core.laws import LAW_CLASSES
from emva_ros.core.spread import load_design
from emva_ros.nodes.planner import Planner
if __name__ == '__main__':
    p = load_design('paper.yaml').nominal
    law = LAW_CLASSES['open_loop'](p, ControllerSettings().for_actuator(describe(p)), 1e-4)
    Planner('process').prepare(law)
    print(*[c.pid for c in multiprocessing.active_children()], flush=True)
    time.sleep(600)
"""


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f'/proc/{pid}/stat') as f:  # a zombie is gone too
        return f.read().split(')')[-1].split()[0] != 'Z'


@pytest.mark.timeout(120)
def test_a_parent_killed_leaves_no_planning_worker(tmp_path):
    """SIGKILL of the process that planned: its worker ends within a poll or two (it
    held the parent's stdout open: a caller waiting for its end hung)."""
    script = tmp_path / 'plans.py'
    script.write_text(ORPHAN)
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    pids = [int(w) for w in proc.stdout.readline().split()]
    assert pids and all(alive(pid) for pid in pids)
    proc.kill()
    proc.wait(10)
    assert proc.stdout.read() == ''  # EOF: no worker holds the pipe any more
    deadline = time.monotonic() + 10
    while any(alive(pid) for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(alive(pid) for pid in pids)


def test_the_planner_mode_is_checked():
    with pytest.raises(ValueError, match="planner: 'fork' is not one of"):
        Planner('fork')


def teardown_module() -> None:
    planner.stop()
