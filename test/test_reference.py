"""The engine reference: crank angle, valve timing, lift profile, cylinder pressure and the
timing the actuator can meet."""
import math

import pytest

from emva_ros.core.actuator import describe
from emva_ros.core.reference import (EngineReference, EngineSettings, cylinder_pressure,
                                     for_actuator, in_window, sealing_deg, timing_problem)

T = 5e-3  # s: a transition profile of 5 ms


def run(ref: EngineReference, seconds: float, dt: float = 1e-4):
    return [ref.step(dt) for _ in range(int(round(seconds / dt)))]


def test_crank_angle_integrates_six_degrees_per_rpm_second():
    ref = EngineReference(EngineSettings(rpm=3000.0, transition_time=T))
    samples = run(ref, 0.1)
    assert ref.revs_deg == pytest.approx(6 * 3000 * 0.1, rel=1e-9)  # 1800 deg
    assert samples[-1].cycle == 2


def test_rpm_ramp_limits_the_crank_acceleration():
    ref = EngineReference(EngineSettings(rpm=3000.0, transition_time=T))
    ref.update(rpm=6000.0, rpm_ramp=10000.0)
    run(ref, 0.1)
    assert ref.rpm == pytest.approx(4000.0)
    run(ref, 0.3)
    assert ref.rpm == 6000.0


def test_the_command_window_wraps_past_720():
    assert in_window(700.0, 650.0, 50.0) and in_window(10.0, 650.0, 50.0)
    assert not in_window(60.0, 650.0, 50.0) and not in_window(640.0, 650.0, 50.0)


@pytest.mark.parametrize('profile', ['transition', 'smooth', 'ideal'])
def test_the_lift_crosses_half_at_the_requested_angles(profile):
    """open_deg and close_deg are where the reference lift crosses 50 %, whatever the
    profile (transition and ramps are centred on them)."""
    s = EngineSettings(rpm=3000.0, open_deg=40.0, close_deg=250.0, profile=profile,
                       transition_time=T, lift=6e-3)
    samples = run(EngineReference(s), 720.0 / (6 * 3000), dt=1e-5)
    crossings = []
    for a, b in zip(samples, samples[1:]):
        if (a.lift - 3e-3) * (b.lift - 3e-3) < 0 or (a.lift - 3e-3) == 0 != b.lift - 3e-3:
            crossings.append(b.crank_deg)
    assert len(crossings) == 2
    assert crossings[0] == pytest.approx(40.0, abs=0.2) and crossings[1] == pytest.approx(250.0,
                                                                                     abs=0.2)
    if profile == 'transition':  # the lift starts 2.5 ms (45 deg) before the opening's 50 %
        first = next(x for x in run(EngineReference(s, crank_deg=700.0), 2e-3, dt=1e-6)
                     if x.lift > 0)
        assert first.crank_deg == pytest.approx(40.0 - 45.0 + 720.0, abs=0.1)
    assert all(x.valve_open == in_window(x.crank_deg, 40.0, 250.0) for x in samples)
    assert {x.open_deg for x in samples} == {40.0}


@pytest.mark.parametrize('profile', ['transition', 'ideal'])
def test_above_retard_rpm_the_closing_is_retarded_by_close_retard_per_1000_rpm(profile):
    """An intake-closing map: at 6000 rpm the default closing (230 deg, 13 deg per 1000
    rpm above 3000) is at 269 deg; the lift crosses 50 % there, the command window and
    the samples (what the events score against) say so; open_deg does not move."""
    s = EngineSettings(rpm=6000.0, profile=profile, transition_time=T, lift=6e-3)
    assert s.closing_deg(3000.0) == 230.0 and s.closing_deg(1000.0) == 230.0
    assert s.closing_deg(6000.0) == pytest.approx(230.0 + 13.0 * 3.0)
    samples = run(EngineReference(s), 720.0 / (6 * 6000), dt=1e-6)
    down = next(b.crank_deg for a, b in zip(samples, samples[1:])
                if a.lift >= 3e-3 > b.lift or (a.lift > 3e-3 and b.lift == 3e-3))
    assert down == pytest.approx(269.0, abs=0.1)
    assert all(x.close_deg == pytest.approx(269.0) for x in samples)
    assert {x.open_deg for x in samples} == {10.0}
    assert all(x.valve_open == in_window(x.crank_deg, 10.0, 269.0) for x in samples)
    assert EngineSettings(close_retard=0.0).closing_deg(6000.0) == 230.0


def test_the_cylinder_is_compressed_only_after_the_lift_profile_has_closed_the_valve():
    s = EngineSettings(rpm=3000.0, open_deg=10.0, close_deg=230.0, transition_time=T)
    seal = sealing_deg(s)
    assert seal == pytest.approx(230.0 + 0.5 * 6 * 3000 * T)  # the closing's 50 % + lead
    ref = EngineReference(s)
    samples = run(ref, 720.0 / (6 * 3000))
    before = [x for x in samples if 200.0 < x.crank_deg < seal - 1.0]
    after = [x for x in samples if seal + 1.0 < x.crank_deg < 350.0]
    assert all(x.lift > 0 and x.cylinder_pressure == s.intake_pressure for x in before)
    assert all(x.lift == 0 for x in after)
    pressures = [x.cylinder_pressure for x in after]
    assert pressures == sorted(pressures) and pressures[-1] > 10 * s.intake_pressure
    peak = max(samples, key=lambda x: x.cylinder_pressure)
    assert 350.0 < peak.crank_deg < 390.0
    assert peak.cylinder_pressure == pytest.approx(s.peak_pressure, rel=0.1)
    assert cylinder_pressure(600.0, s) == s.exhaust_pressure


def test_during_an_rpm_ramp_the_cylinder_seals_where_the_present_speed_closes_the_valve():
    """Ramping to 6000 rpm and now at 4500, the reference closes the valve at 4500 rpm's
    retarded angle: the charge is compressed from that angle on, not from 6000 rpm's."""
    s = EngineSettings(rpm=6000.0, transition_time=T)
    now, target = sealing_deg(s, 4500.0), sealing_deg(s)
    assert now < target - 10.0
    ref = EngineReference(s)
    ref.rpm = 4500.0  # part way up the ramp
    ref.revs_deg = 0.5 * (now + target)
    sample = ref.sample()
    assert sample.close_deg == pytest.approx(s.closing_deg(4500.0))
    assert sample.lift == 0.0
    assert sample.cylinder_pressure > s.intake_pressure
    assert cylinder_pressure(sample.crank_deg, s) == s.intake_pressure  # at 6000 rpm: open


def test_the_transition_defaults_to_the_actuators_half_period(paper):
    act = describe(paper)
    s = for_actuator(EngineSettings(), act)
    assert s.transition_time == act.half_period == pytest.approx(
        math.pi * math.sqrt(0.41 / 150e3))
    assert s.lift == paper.mechanics.lift
    assert for_actuator(EngineSettings(transition_time=T), act).transition_time == T


@pytest.mark.parametrize('rpm', [600.0, 1000.0, 2000.0, 3000.0, 4000.0, 5000.0, 6000.0])
def test_the_default_timing_is_feasible_at_every_speed(paper, rpm):
    assert timing_problem(EngineSettings(), describe(paper), rpm) is None


@pytest.mark.parametrize('changes,name,says', [
    (dict(close_deg=310.0), 'close_deg', 'after latest_seat_deg'),  # seats after TDC - 30
    (dict(open_deg=690.0), 'open_deg', 'before earliest_lift_deg'),
    (dict(close_deg=170.0), 'close_deg', 'min_dwell'),  # 212 at 6000: 202 deg are too few
])
def test_a_timing_the_actuator_cannot_meet_at_6000_rpm_is_refused_naming_it(paper, changes,
                                                                              name, says):
    why = timing_problem(EngineSettings(**changes), describe(paper), 6000.0)
    assert why is not None and why.startswith(f'{name}: at 6000 rpm') and says in why
    assert timing_problem(EngineSettings(**changes), describe(paper), 600.0) is None
