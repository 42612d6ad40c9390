"""The valve-event detector on synthetic trajectories with known answers (issue 4)."""
import math

import pytest

from emva_ros.core.events import EventDetector, Sample
from emva_ros.core.plant import Impact

LIFT, DT, T_HALF = 6e-3, 1e-5, 5.2e-3  # full lift [m], sample step [s], half period [s]


def sample(t, lift, is_open, energy=0.0):
    return Sample(t, (t * 18000.0) % 720.0, 3000.0, 0, is_open, lift, lift, 1e-3, 1e-3,
                  0.0, 10.0, energy, 0.0)


def cosine_opening(det, impact=None, t0=1e-3):
    """Command at t0, then a cosine swing from 0 to LIFT over T_HALF."""
    closed = []
    k = 0
    while True:
        t = k * DT
        tau = t - t0
        if tau < 0:
            lift = 0.0
        elif tau < T_HALF:
            lift = 0.5 * LIFT * (1 - math.cos(math.pi * tau / T_HALF))
        else:
            lift = LIFT
        imps = [impact] if impact and abs(t - impact.time) < DT / 2 else []
        closed += det.update(sample(t, lift, t >= t0, energy=2.0 * t), imps)
        k += 1
        if t > t0 + T_HALF + 3e-3:
            return closed + det.flush()


def test_cosine_swing_gives_the_analytic_5_95_time():
    ev, = cosine_opening(EventDetector(LIFT), Impact(1e-3 + T_HALF, 'lower_pole', 0.37))
    expected = (math.acos(-0.9) - math.acos(0.9)) / math.pi * T_HALF
    assert ev.kind == 'opening'
    assert ev.transition_time == pytest.approx(expected, rel=1e-3)
    assert ev.t5 == pytest.approx(1e-3 + math.acos(0.9) / math.pi * T_HALF, abs=DT)


def test_known_impact_speed_is_reported_to_one_percent():
    ev, = cosine_opening(EventDetector(LIFT), Impact(1e-3 + T_HALF, 'lower_pole', 0.3712))
    assert ev.landing_velocity == pytest.approx(0.3712, rel=1e-2)
    assert ev.arrival_time == pytest.approx(1e-3 + T_HALF)
    assert not ev.missed
    # 2 W from the command to the record's close, 1 ms (settle) after the contact
    assert ev.energy == pytest.approx(2.0 * (T_HALF + 1e-3), abs=2.0 * 2 * DT)


def test_a_transition_without_contact_is_a_missed_catch():
    ev, = cosine_opening(EventDetector(LIFT), impact=None)
    assert ev.missed and ev.landing_velocity is None


def test_bounces_are_counted():
    det = EventDetector(LIFT)
    first = Impact(1e-3 + T_HALF, 'lower_pole', 0.5)
    events = []
    for k in range(1200):
        t = k * DT
        imps = []
        if k == 620:
            imps = [first]
        elif k == 650:
            imps = [Impact(t, 'lower_pole', 0.1)]
        events += det.update(sample(t, LIFT if t > 2e-3 else 0.0, t >= 1e-3), imps)
    assert events and events[0].bounces == 1
