"""The lockstep gate and the pacing, without a ROS graph."""
import time

import pytest

from emva_ros.core.lockstep import LockstepGate, Pacer

T0, P = 1_000_000_000, 100_000  # ns


def test_a_period_steps_once_its_command_and_reference_are_in():
    gate: LockstepGate[str] = LockstepGate(T0, P)
    assert gate.take(reference_expected=False) is None  # no command yet
    assert not gate.offer(T0 + P, (1.0, 2.0)) and gate.stale == 1  # not for t_0
    assert gate.offer(T0, (1.0, 2.0))
    assert gate.take(reference_expected=True) is None  # the reference does not cover t_0
    gate.track.replace([T0, T0 + P], ['r0', 'r1'])
    assert gate.take(reference_expected=True) == ((1.0, 2.0), 'r0')
    assert gate.steps == 1 and gate.now_ns == T0 + P and gate.pending is None
    assert gate.take(reference_expected=True) is None  # the next period needs its command
    # the answer to a re-sent state of t_0, after the first stepped it: a repeat
    assert not gate.offer(T0, (1.0, 2.0)) and (gate.repeats, gate.stale) == (1, 1)
    assert not gate.offer(T0 - P, (1.0, 2.0)) and (gate.repeats, gate.stale) == (1, 2)


def test_without_a_reference_the_gate_steps_on_the_command_alone():
    gate: LockstepGate[str] = LockstepGate(T0, P)
    gate.offer(T0, (0.0, 0.0))
    assert gate.take(reference_expected=False) == ((0.0, 0.0), None)


def test_the_pacer_holds_simulated_time_to_the_factor():
    pacer = Pacer(0.5)  # half real time: 10 ms simulated take 20 ms
    wall0 = time.monotonic()
    pacer.start(0.0)
    for k in range(1, 11):
        pacer.pace(k * 1e-3)
    assert time.monotonic() - wall0 >= 0.02 - 1e-3
    fast = Pacer(0.0)
    fast.start(0.0)
    t = time.monotonic()
    fast.pace(100.0)  # as fast as possible: never sleeps
    assert time.monotonic() - t < 0.01


@pytest.mark.parametrize('factor', [1.0, 0.1])
def test_pacing_counts_from_the_first_period_not_from_construction(factor):
    pacer = Pacer(factor)
    time.sleep(0.05)  # start-up: does not count
    pacer.start(5.0)
    t = time.monotonic()
    pacer.pace(5.0 + 1e-3 * factor)
    assert time.monotonic() - t < 0.01 + 2e-3  # one period's worth, not the start-up wait
