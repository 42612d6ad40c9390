"""The engine reference: crank angle, valve command, lift profile and cylinder pressure."""
import pytest

from emva_ros.core.reference import (EngineReference, EngineSettings, cylinder_pressure,
                                     in_window, sealing_deg)


def run(ref: EngineReference, seconds: float, dt: float = 1e-4):
    return [ref.step(dt) for _ in range(int(round(seconds / dt)))]


def test_crank_angle_integrates_six_degrees_per_rpm_second():
    ref = EngineReference(EngineSettings(rpm=3000.0))
    samples = run(ref, 0.1)
    assert ref.revs_deg == pytest.approx(6 * 3000 * 0.1, rel=1e-9)  # 1800 deg
    assert samples[-1].cycle == 2


def test_rpm_ramp_limits_the_crank_acceleration():
    ref = EngineReference(EngineSettings(rpm=3000.0))
    ref.update(rpm=6000.0, rpm_ramp=10000.0)
    run(ref, 0.1)
    assert ref.rpm == pytest.approx(4000.0)
    run(ref, 0.3)
    assert ref.rpm == 6000.0


def test_the_command_window_wraps_past_720():
    assert in_window(700.0, 650.0, 50.0) and in_window(10.0, 650.0, 50.0)
    assert not in_window(60.0, 650.0, 50.0) and not in_window(640.0, 650.0, 50.0)


def test_the_cylinder_is_compressed_only_after_the_lift_profile_has_closed_the_valve():
    s = EngineSettings(rpm=3000.0, open_deg=10.0, close_deg=230.0)
    seal = sealing_deg(s)
    assert seal == pytest.approx(230.0 + 6 * 3000 * s.transition_time)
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
