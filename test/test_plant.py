"""The plant: energy, modes, integrator accuracy, holding, release and catch (issue 2)."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from emva_ros.core import linear
from emva_ros.core.controller import ValveController
from emva_ros.core.plant import Plant, mechanical_energy
from emva_ros.core.reference import START_CRANK_DEG, EngineReference, EngineSettings
from emva_ros.core.rig import Rig
from emva_ros.core.simulation import bench, cycles_duration, measure


def undamped(p):
    return p.replace(mechanics={'c_m': 0.0, 'c_l': 0.0}, loads={'oil_viscosity': 0.0})


def test_energy_is_conserved_without_damping(paper):
    """Test 1: coils off, no damping or friction: energy constant to 1e-6 over 100 ms."""
    p = undamped(paper)
    plant = Plant(p)
    plant.reset('rest')
    plant.y[0] += 1.0e-3
    plant.y[1] += 0.5e-3
    rest = mechanical_energy(p, [0.0] * 10)
    e0 = plant.mechanical_energy() - rest  # energy of the motion, not of the preloads
    peak = 0.0
    for _ in range(1000):
        assert not plant.step(0.0, 0.0), 'must not touch a stop'
        peak = max(peak, abs(plant.mechanical_energy() - rest - e0))
    assert peak / e0 < 1e-6


def _period(x: np.ndarray, dt: float) -> float:
    """Mean period from interpolated upward zero crossings."""
    k = np.where((x[:-1] < 0) & (x[1:] >= 0))[0]
    t = (k + x[k] / (x[k] - x[k + 1])) * dt
    return float(np.mean(np.diff(t)))


@pytest.mark.parametrize('mode', [0, 1])
def test_free_response_frequencies_match_linear_modes(paper, mode):
    """Test 2: start on one undamped eigenvector; its frequency within 1 % of A's."""
    p = undamped(paper)
    a, *_ = linear.state_matrices(p)
    k = -a[2:, :2]  # mass-normalised stiffness of eq (23)
    w2, vec = np.linalg.eig(k)
    order = np.argsort(w2)
    omega, shape = np.sqrt(w2[order[mode]]), vec[:, order[mode]]
    plant = Plant(p)
    plant.reset('rest')
    plant.y[0], plant.y[1] = (0.3e-3 * shape / np.max(np.abs(shape)))
    xs = []
    for _ in range(2000):
        plant.step(0.0, 0.0)
        xs.append(plant.y[0])
    measured = 2 * np.pi / _period(np.array(xs), plant.period)
    assert measured == pytest.approx(omega, rel=1e-2)
    ev = linear.modes(p)
    assert np.min(np.abs(np.abs(ev.imag) - omega)) < 1e-6 * omega


def test_integrator_matches_dop853_over_a_transition(paper):
    """Test 4: release, flight and catch; RK4 vs solve_ivp DOP853 (rtol 1e-10): each
    period from the same state (the step's own error, also across the stiff impact and
    the bounces), and the whole flight up to the first contact without restarting. A
    step across a bounce's impact is off by up to 1.1 mm/s (0.91 with the hold pumping
    the rebound, hold.rebound 0; 0.49 with 32 contact substeps instead of 16): within 2
    mm/s, a twenty-fifth of the speed estimate's noise (0.05 m/s rms in flight)."""
    plant = Plant(paper)
    plant.reset('closed', current_upper=9.0)
    ctl = ValveController(paper, law='open_loop', phase='closed')
    states, inputs, first_contact = [list(plant.y)], [], None
    for k in range(100):  # 10 ms: release, flight, landing on the lower face
        volts = ctl.step(measure(plant), True)
        if plant.step(*volts) and first_contact is None:
            first_contact = k
        inputs.append(plant.applied)
        states.append(list(plant.y))
    assert plant.y[0] == pytest.approx(0.5 * paper.stroke, abs=50e-6), 'must have landed'

    def dop853(y, vu, vl):
        y = solve_ivp(lambda t, s: plant.rhs(s, vu, vl, 0.0), (0.0, plant.period), y,
                      method='DOP853', rtol=1e-10, atol=1e-13).y[:, -1]
        y[4:6] = np.maximum(y[4:6], 0.0)  # the half bridge, as in the plant
        return y
    local_x = local_v = flight_x = flight_v = 0.0
    y = np.array(states[0])
    for k, (vu, vl) in enumerate(inputs):
        ref = np.array(states[k + 1])
        step = dop853(np.array(states[k]), vu, vl)
        local_x = max(local_x, *np.abs(step[:2] - ref[:2]))
        local_v = max(local_v, *np.abs(step[2:4] - ref[2:4]))
        if k < first_contact:
            y = dop853(y, vu, vl)
            flight_x = max(flight_x, *np.abs(y[:2] - ref[:2]))
            flight_v = max(flight_v, *np.abs(y[2:4] - ref[2:4]))
    assert local_x < 1e-7 and local_v < 2e-3
    assert flight_x < 1e-6 and flight_v < 1e-3


def test_halving_the_steps_changes_no_landing_or_seating_speed_by_2_percent(paper):
    """Issue 12: the integrator is converged at the defaults. The same coil voltages (a
    PID run's, 2 cycles at 3000 rpm, on the stiff seat and faces) replayed with every RK4
    step halved change no landing or seating speed by more than 2 %."""
    sim = bench(paper, 'pid', sensing='oracle')
    trace = sim.run(cycles_duration(2, 3000.0))
    volts = list(zip(trace.array('voltage_upper'), trace.array('voltage_lower')))

    def replay(p):
        pl = Plant(p)
        pl.reset('closed', current_upper=sim.controller.settings.hold_current, t0=1e-3)
        ref = EngineReference(sim.reference.settings, START_CRANK_DEG, t0=1e-3)
        rig = Rig(pl)
        events = []
        for v in volts:
            events += rig.advance(v, ref.sample()).events
            ref.step(pl.period)
        events += rig.close()
        return [(e.landing_velocity, e.seating_velocity) for e in events]
    s = paper.solver
    base = replay(paper)
    fine = replay(paper.replace(solver={'substeps': 2 * s.substeps,
                                        'contact_substeps': 2 * s.contact_substeps}))
    assert len(base) == len(fine) == 4
    for (land, seat), (land2, seat2) in zip(base, fine):
        assert land2 == pytest.approx(land, rel=0.02)
        assert (seat is None and seat2 is None) or seat2 == pytest.approx(seat, rel=0.02)


def test_holding_current_keeps_the_armature_seated(paper):
    """Test 6a: with the holding current the armature stays on the upper face 20 ms."""
    plant = Plant(paper)
    ctl = ValveController(paper, law='open_loop', phase='closed')
    plant.reset('closed', current_upper=ctl.settings.hold_current)
    x0 = plant.y[0]
    for _ in range(200):
        plant.step(*ctl.step(measure(plant), False))
    assert abs(plant.y[0] - x0) < 1e-6


def test_without_flux_the_armature_leaves_the_face(paper):
    plant = Plant(paper)
    plant.reset('closed', current_upper=9.0)
    assert plant.y[0] < -0.5 * paper.stroke  # seated (contact penetration)
    plant.y[4] = 0.0  # holding flux gone
    for _ in range(30):
        plant.step(0.0, 0.0)
    assert plant.y[0] > -0.5 * paper.stroke + 1e-3


@pytest.mark.parametrize('rpm', [3000.0, 6000.0])
def test_open_loop_releases_and_catches_both_ways(paper, rpm):
    """Test 6b: the open-loop sequencer opens and closes the valve every cycle with the
    default (feasible) valve timing, at 3000 and 6000 rpm."""
    trace = bench(paper, 'open_loop', EngineSettings(rpm=rpm), sensing='oracle').run(
        cycles_duration(2, rpm))
    kinds = [e.kind for e in trace.events]
    assert kinds == ['opening', 'closing'] * 2
    assert not any(e.missed for e in trace.events), [e.as_dict() for e in trace.events]
    for e in trace.events:
        assert e.landing_velocity > 0 and 2e-3 < e.transition_time < 6e-3


def test_published_forces_balance_the_integrated_accelerations(paper):
    """Signals (what /emva/forces publishes) recomputes the force laws of the rhs:
    on each body they must sum to mass x the rhs acceleration, in flight and seated."""
    plant = Plant(paper)
    ctl = ValveController(paper, law='open_loop', phase='closed')
    plant.reset('closed', current_upper=ctl.settings.hold_current)
    m = paper.mechanics
    for k in range(120):
        plant.step(*ctl.step(measure(plant), True))
        s = plant.signals()
        armature = (s.force_lower - s.force_upper + s.spring_upper - s.stem
                    + s.contact_upper - s.contact_lower)
        valve = s.stem + s.spring_lower + s.friction + s.gas + s.contact_seat
        assert armature == pytest.approx(m.m_a * s.a_a, rel=1e-9, abs=1e-6), k
        assert valve == pytest.approx(m.m_v * s.a_v, rel=1e-9, abs=1e-6), k


def test_a_zero_lash_actuator_closes_on_its_seat_and_cycles(paper):
    """A hydraulic lash adjuster (lash 0): the geometry still closes (valve on its seat,
    the stem then carries the preload), the stroke shrinks by the lash, and the open loop
    opens and closes every cycle with both faces caught."""
    p = paper.replace(mechanics={'lash': 0.0})
    assert p.stroke < paper.stroke
    plant = Plant(p)
    plant.reset('closed', current_upper=9.0)
    assert plant.y[1] <= p.seat_position + 1e-6  # valve pressed on its seat
    trace = bench(p, 'open_loop', EngineSettings(rpm=3000.0), sensing='oracle').run(
        cycles_duration(2, 3000.0))
    assert [e.kind for e in trace.events] == ['opening', 'closing'] * 2
    assert not any(e.missed for e in trace.events), [e.as_dict() for e in trace.events]
    assert all(e.seating_velocity > 0 for e in trace.events if e.kind == 'closing')


def test_a_trace_row_holds_the_reference_of_its_own_instant(paper):
    """Each row's crank angle is the reference's at the row's time (the plant's, at the
    period's end): 6 rpm deg per second on from the start angle, as the events score
    the lift against it."""
    from emva_ros.core.reference import START_CRANK_DEG
    sim = bench(paper, 'pid')
    trace = sim.run(2e-3)
    t, crank = trace.array('t'), trace.array('crank_deg')
    expected = (START_CRANK_DEG + 6.0 * 3000.0 * (t - 1e-3)) % 720.0
    assert np.allclose(crank, expected, atol=1e-6)
