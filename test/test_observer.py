"""The controller's state estimate from the sensors (core.observer)."""
import numpy as np
import pytest

from emva_ros.core.observer import Observer, OracleEstimator
from emva_ros.core.sensors import Reading, SensorSettings
from emva_ros.core.simulation import bench


def flight_errors(sim, periods=800):
    """Estimate minus truth at the same instants, in flight (0.2 mm off both faces)."""
    rows = []
    for _ in range(periods):
        truth = sim.plant.signals()
        m = sim.estimate()
        rows.append((truth.x_a, truth.v_a, m.x_a, m.v_a))
        r = sim.reference.sample()
        sim.last = sim.rig.advance(sim.controller.step(m, r.valve_open), r)
        sim.reference.step(sim.plant.period)
    a = np.array(rows)
    half = 0.5 * sim.plant.params.stroke
    flying = np.abs(np.abs(a[:, 0]) - half) > 2e-4
    return a[flying, 2] - a[flying, 0], a[flying, 3] - a[flying, 1]


def test_the_observer_tracks_the_flight_through_the_default_sensors(paper):
    """A PID run on the nominal actuator (two cycles at 3000 rpm): position within 20 um
    and velocity within 0.1 m/s rms in flight, with a 3 um, 2.4 um-resolution,
    one-period-late, 5 kHz position sensor and noisy currents."""
    ex, ev = flight_errors(bench(paper, 'pid', sensing='sensors'))
    assert len(ex) > 100
    assert np.sqrt(np.mean(ex ** 2)) < 20e-6
    assert np.sqrt(np.mean(ev ** 2)) < 0.1


def test_the_process_noise_is_a_force_over_a_period(paper):
    """accel_noise is a force [N] acting for one period (velocity kick f T / m): a
    believable one (30 N, the disturbance's rate 1e3 N/s^0.5) smooths the velocity
    estimate in flight to well below the default's, which trusts the reading (3e5 N: its
    velocity is the reading's difference, about 0.05 m/s rms). Read as a velocity's
    variance, (f / m)^2 made both filters that one."""
    from emva_ros.core.observer import ObserverSettings
    believable = ObserverSettings(accel_noise=30.0, force_noise=1e3)
    rms = [np.sqrt(np.mean(flight_errors(bench(paper, 'pid', observer=o))[1] ** 2))
           for o in (ObserverSettings(), believable)]
    assert rms[0] > 0.03 and rms[1] < 0.6 * rms[0]


def test_ideal_sensors_make_the_estimate_follow_the_truth(paper):
    ex, ev = flight_errors(bench(paper, 'pid', sensing='sensors',
                                 sensors=SensorSettings(ideal=True)))
    assert np.max(np.abs(ex)) < 1e-6 and np.sqrt(np.mean(ev ** 2)) < 0.02


def test_the_resistance_estimate_finds_a_hot_coil(paper):
    """While the upper coil holds, V = R i: the estimate moves from the model's 0.35 ohm
    to the hot coil's 0.47 ohm (100 K above 20 C)."""
    hot = paper.replace(coil={'resistance': 0.35 * 1.393})
    sim = bench(hot, 'pid', model=paper, sensing='sensors')
    assert isinstance(sim.observer, Observer)
    for _ in range(1000):  # 100 ms of holding (five time constants)
        sim.last = sim.rig.advance(sim.controller.step(sim.estimate(), False),
                                   sim.reference.sample())
    assert sim.observer.resistance == pytest.approx(0.35 * 1.393, rel=0.03)


def test_the_oracle_reads_the_true_state(paper):
    sim = bench(paper, 'pid', sensing='oracle')
    s = sim.plant.signals()
    m = OracleEstimator().update(s, sim.plant.t)
    assert (m.x_a, m.v_v, m.flux_upper) == (s.x_a, s.v_v, s.flux_upper)
    assert Reading._fields == ('x_a', 'current_upper', 'current_lower', 'voltage_upper',
                               'voltage_lower', 'supply')
