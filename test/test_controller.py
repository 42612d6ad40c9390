"""Controllers in the core: swaps, refusals, the flight plan (issue 2)."""

import re
from dataclasses import replace

import pytest

from emva_ros.core.controller import ControllerSettings, ValveController
from emva_ros.core.plant import Plant
from emva_ros.core.reference import EngineSettings
from emva_ros.core.simulation import bench, cycles_duration, measure
from emva_ros.core.sensors import SensorSettings


def fly(paper, law, steps, switch_at=None, to=None):
    """An opening from the closed hold: (demands, controller)."""
    ctl = ValveController(paper, law=law)
    plant = Plant(paper)
    plant.reset('closed', current_upper=ctl.settings.hold_current)
    demands = []
    for k in range(steps):
        if k == switch_at:
            ctl.select(to, plant.t)
        plant.step(*ctl.step(measure(plant), True))
        demands.append((plant.t - plant.period, ctl.last_demand, ctl.phase))
    return demands, ctl


def test_swap_in_flight_blends_the_demand_exactly(paper):
    """pid -> open_loop at step 20 (2 ms into the opening): the catching coil's demand
    is new + w (old - new), w = 1 - (t - t_swap) / blend_time, then the new law's."""
    demands, ctl = fly(paper, 'pid', 40, switch_at=20, to='open_loop')
    s = ctl.settings
    assert demands[20][2] == 'opening'
    old = demands[19][1]
    new = s.catch_current  # open loop after catch_delay: a known demand
    t_swap = demands[20][0]
    n = round(s.blend_time / 1e-4)
    for t, got, _ in demands[20:20 + n]:
        w = 1.0 - (t - t_swap) / s.blend_time
        assert got == pytest.approx(new + w * (old - new), abs=1e-9)
    assert all(d[1] == pytest.approx(new) for d in demands[20 + n:] if d[2] == 'opening')
    assert abs(old - new) > 5.0  # the blend had something to do


def test_swap_in_hold_changes_nothing(paper):
    a, _ = fly(paper, 'pid', 5)
    b, _ = fly(paper, 'pid', 5, switch_at=0, to='lqr')
    assert a == b  # nothing flies in the first 5 periods: the hold is shared


def test_unknown_law_is_refused_and_nothing_changes(paper):
    ctl = ValveController(paper, law='pid')
    with pytest.raises(ValueError, match='controller_type must be one of'):
        ctl.select('bogus', 0.0)
    assert ctl.law.name == 'pid' and ctl.switches == []


def test_bad_lqr_weight_is_refused_and_nothing_changes(paper):
    ctl = ValveController(paper, law='lqr')
    k0 = ctl.law.k.copy()
    with pytest.raises(ValueError, match=re.escape('lqr.force: -1.0 is outside [0.001')):
        ctl.configure(lqr_force=-1.0)
    assert ctl.settings.lqr_force == 100.0 and (ctl.law.k == k0).all()
    ctl.configure(lqr_position=5e-4)  # redesigned on change
    assert ctl.law.k[0] > k0[0]


@pytest.mark.parametrize('law, change, names', [
    ('pid', {'pid_bandwidth': 1000.0}, 'pid.bandwidth'),
    ('lqr', {'lqr_position': 1e-5}, 'lqr.position, lqr.velocity, lqr.force'),
    ('pid', {'pid_gain_source': 'paper', 'pid_kp': 1e8}, 'pid.kp, pid.ki, pid.kd')])
def test_gains_that_destabilise_the_sampled_loop_are_refused(paper, law, change, names):
    """A gain the sampled model (one period of delay, the flux loop) cannot take is
    refused naming the parameters, and the running law stays."""
    ctl = ValveController(paper, law=law)
    before = ctl.law
    with pytest.raises(ValueError, match=re.escape(names) + '.*unstable.*spectral radius'):
        ctl.configure(**change)
    assert ctl.law is before


def test_paper_gains_are_the_printed_ones(paper):
    lqr = ValveController(paper, ControllerSettings(lqr_gain_source='paper'), law='lqr')
    assert list(lqr.law.k) == [5230.0, 6380.0, 874.2, 829.0]
    pid = ValveController(paper, ControllerSettings(pid_gain_source='paper'), law='pid')
    assert (pid.law.kp, pid.law.ki, pid.law.kd) == (38020.0, 520.0, 7.85)
    assert not pid.law.path_domain and not lqr.law.path_domain  # in time, as eq (28)


def test_flight_plan_lands_softly_on_the_model(paper):
    """The flux profile searched on the plant model lands there below 0.23 m/s, within
    the time limit, with the soft-capture flux above the constant one."""
    ctl = ValveController(paper, law='pid')
    for d in (+1, -1):
        plan = ctl.law.plan(d)
        assert 0 < plan.flux < plan.soft_flux
        assert 0 < plan.landing_speed < 0.23
        assert 0 < plan.motion_time < plan.lead < plan.duration
        assert plan.duration <= ctl.settings.plan_max_time + 2e-4


@pytest.mark.parametrize('law', ['pid', 'lqr'])
def test_with_the_true_state_the_closed_loop_lands_softly_every_cycle(paper, law):
    """The paper's claim on its own terms (the controller knows the actuator and reads
    its true state): PID and LQR land at or below 0.23 m/s with 5-95 % transitions no
    longer than 3.6 ms, every cycle, at 3000 rpm. (Through the sensors, on actuators of
    the spread and at 6000 rpm they do not: docs/reproduction.md.)"""
    events = bench(paper, law, sensing='oracle').run(cycles_duration(3, 3000.0)).events
    assert [e.kind for e in events] == ['opening', 'closing'] * 3
    for e in events:
        assert not e.missed
        assert e.landing_velocity <= 0.23, e.as_dict()
        assert e.transition_time <= 3.6e-3, e.as_dict()


def test_on_the_true_state_the_feedback_lands_softer_than_the_plan_alone(paper):
    """``feedforward`` (the plan, no feedback) flown on the model it was made on, from the
    true state, does not land as softly as its model said: each closing starts from the
    last catch's ringing, not from rest. A hold that pumps the rebound (``hold.rebound``
    0) rings hardest: the plan alone's closings land at 0.31 m/s, PID's at 0.13. The
    default rebound hold takes most of the ringing off (the plan alone 0.16 m/s, PID
    0.14, measured): PID's path feedback lands softer than the plan alone either way,
    below the paper's 0.23 m/s."""
    def worst(law, hold_rebound):
        settings = ControllerSettings(hold_rebound=hold_rebound)
        events = bench(paper, law, sensing='oracle',
                       settings=settings).run(cycles_duration(3, 3000.0)).events
        assert not any(e.missed for e in events)
        return max(e.landing_velocity for e in events)
    default = ControllerSettings().hold_rebound
    assert default > 0.0
    plan_alone, pid = worst('feedforward', 0.0), worst('pid', 0.0)
    assert pid <= 0.23 < plan_alone
    held_plan, held_pid = worst('feedforward', default), worst('pid', default)
    assert held_pid < held_plan < plan_alone and held_pid <= 0.23


def _disturbed(paper, law, force, settings=ControllerSettings()):
    """Events of 6 cycles at 3000 rpm through the sensors, a constant force [N] on the
    armature that the controller's model does not have (the first two transitions and
    the last, cut by the run's end, left out)."""
    sim = bench(paper, law, settings=settings)
    sim.plant.set_armature_force(force)
    return sim.run(cycles_duration(6, 3000.0)).events[2:-1]


# Measured on the way here: without the catch guard PID at +40 N turned 1 closing of 9
# back 0.28 mm short of the face (then landed at 0.43 m/s), the plan alone none: once the
# valve is estimated seated the law stops cancelling the estimated force (the seat rule,
# next test), right for a force on the valve, wrong for this one on the armature, which
# meets 40 N uncancelled over its last 1.5 mm (the observer cannot tell where its one
# estimated force acts). PID's catch guard (``pid.catch_guard``, 0.5 and its default 1)
# catches it; LQR turned 3 openings of 9 back (0.11-0.13 mm) until ``catch_floor`` (test below).
# The claim held until the events opened a record at a 5 % departure: the plan alone's
# hard landings (0.84 m/s) rebound past 5 % of the lift and 4 of its 9 transitions were
# scored failed that never failed.
@pytest.mark.parametrize('law', ['pid', 'lqr', 'learning'])
@pytest.mark.parametrize('force', [-40.0, 40.0])
def test_feedback_rejects_an_unmodelled_force_better_than_the_plan_alone(paper, law, force):
    """With +-40 N on the armature that the model lacks, each feedback law fails no more
    catches than the plan alone and lands its worst caught transition softer."""
    plan = _disturbed(paper, 'feedforward', force)
    fed = _disturbed(paper, law, force)
    assert sum(e.missed for e in fed) <= sum(e.missed for e in plan)

    def worst(events):
        return max(e.landing_velocity for e in events if not e.missed)
    assert worst(fed) < worst(plan)


@pytest.mark.parametrize('law', ['pid', 'lqr'])
def test_a_valve_force_is_not_cancelled_once_the_seat_carries_it(paper, law, monkeypatch):
    """-40 N on the *valve* (it closes it): on a closing the valve seats first and the
    seat takes that force; cancelling it for the armature's last millimetre brakes the
    armature into a turn-back. Over four sensor-noise seeds (8 cycles each, through the
    sensors) the rule fails fewer closings than cancelling throughout. Over 8 seeds x 8
    cycles (64 closings), measured: PID 13 against 29 (its catch guard at 0.5: 10 against
    25; without it 1 against 15, but then 54 of the 64 openings, against the force,
    failed; with the guard none),
    LQR 43 against 57 (with the hold pumping the rebound, hold.rebound 0: 37 against 57).
    PID's failed closings turn back 30-40 um short of the face after the valve seats at
    1.9 m/s; LQR's closings under this force stay fragile: the noise seed decides many
    of them (measured, not mended)."""
    from emva_ros.core import laws
    from emva_ros.core.sensors import SensorSettings
    plant = paper.replace(loads={'disturbance_force': -40.0})

    def failed_closings() -> int:
        failed = 0
        for seed in range(4):
            sim = bench(plant, law, model=paper, sensors=SensorSettings(seed=seed))
            events = sim.run(cycles_duration(8, 3000.0)).events
            closings = [e for e in events if e.kind == 'closing']
            assert len(closings) >= 7
            failed += sum(e.missed for e in closings)
        return failed
    ruled = failed_closings()
    monkeypatch.setattr(laws, 'SEAT_BAND', -1.0)  # the valve never counts as seated
    throughout = failed_closings()
    assert ruled < throughout, (ruled, throughout)


def test_learning_slows_the_approach_of_a_mismatched_actuator(paper):
    """On an actuator drawn from the spread (seed 7, the controller on the nominal
    model) the learning law's estimated landing falls over 12 cycles toward its target,
    and the true landings of the last cycles are softer than its first ones."""
    from emva_ros.core.spread import load_design
    design = load_design('paper.yaml')
    sim = bench(design.instance(7), 'learning', model=design.nominal)
    events = sim.run(cycles_duration(12, 3000.0)).events[:-1]
    law = sim.controller.law
    assert law.flights[1] >= 10 and law.flights[-1] >= 10
    assert law.slowdown[1] > 0.0 or law.slowdown[-1] > 0.0
    first = [e.landing_velocity for e in events[1:5]]
    last = [e.landing_velocity for e in events[-6:]]
    assert not any(e.missed for e in events[-6:])
    assert max(last) < max(first)


def test_a_swap_back_resumes_the_learned_state(paper):
    """learning -> lqr in flight (bumpless blend) -> learning: the law swapped back in is
    the one that learned, its slowdown and flight counts intact."""
    sim = bench(paper, 'learning')
    ctl = sim.controller
    sim.run(cycles_duration(3, 3000.0))
    learned = ctl.law
    state = learned.state()
    while ctl.flight is None:
        sim.step()
    for _ in range(5):
        sim.step()
    ctl.select('lqr', sim.plant.t)
    assert ctl.blend is not None  # in flight: blended
    for _ in range(200):
        sim.step()
    ctl.select('learning', sim.plant.t)
    assert ctl.law is learned
    assert learned.state()['slowdown_opening_m_s'] == state['slowdown_opening_m_s']
    assert learned.flights[1] >= state['flights_opening']


def test_the_timing_check_uses_the_laws_own_flights(paper):
    """Without the closing's retard (close_retard 0) the default event's 50 % points are
    220 deg apart at 6000 rpm: that fits the free flight but not the laws' flights (the
    soft plans' opening lands ~4.9 ms after its 50 % point, the open loop's catch current
    slows its flight). The controller's check says so, naming close_deg; at 3000 rpm
    every law fits."""
    from emva_ros.core.actuator import describe
    from emva_ros.core.reference import EngineSettings, for_actuator, timing_problem
    engine = for_actuator(EngineSettings(close_retard=0.0), describe(paper))
    assert timing_problem(engine, describe(paper), 6000.0) is None  # free flight fits
    for law in ('open_loop', 'pid'):
        ctl = ValveController(paper, law=law)
        assert ctl.timing_problem(engine, 3000.0) is None
        why = ctl.timing_problem(engine, 6000.0)
        assert why is not None and why.startswith('close_deg: at 6000 rpm')
        t = ctl.law.times(1)
        assert 0.0 < t.motion < t.lead < t.landing <= ctl.settings.catch_timeout
    plan = ValveController(paper, law='pid').law.times(1)
    free = ValveController(paper, law='open_loop').law.times(1)
    assert plan.landing - plan.lead > free.landing - free.lead  # the soft approach is slow


@pytest.mark.parametrize('law', ['open_loop', 'feedforward', 'pid', 'lqr', 'learning'])
def test_the_default_timing_fits_every_laws_flights_up_to_5000_rpm(paper, law):
    """The closing's retard above 3000 rpm (close_retard, 256 deg at 5000) makes room for
    the flights each law plans up to 5000 rpm (without it the plan laws do not fit from
    about 5100); at 6000 rpm (269 deg) the open loop and the free flight fit, the plans'
    quick flights (the opening 6.8 ms to its landing) miss by a degree, and the check
    says so."""
    from emva_ros.core.actuator import describe
    from emva_ros.core.reference import EngineSettings, for_actuator, timing_problem
    engine = for_actuator(EngineSettings(), describe(paper))
    ctl = ValveController(paper, law=law)
    for rpm in (600.0, 1500.0, 3000.0, 4500.0, 5000.0):
        assert ctl.timing_problem(engine, rpm) is None, rpm
        assert timing_problem(engine, describe(paper), rpm) is None, rpm
    unretarded = for_actuator(EngineSettings(close_retard=0.0), describe(paper))
    if law != 'open_loop':
        assert ctl.timing_problem(unretarded, 5500.0) is not None
    why = ctl.timing_problem(engine, 6000.0)
    assert (why is None) == (law == 'open_loop'), why
    assert why is None or why.startswith('close_deg: at 6000 rpm') and 'it is at 269' in why
    assert timing_problem(engine, describe(paper), 6000.0) is None


def test_the_timing_check_seats_a_closing_when_its_valve_seats(paper):
    """'Seated by latest_seat_deg' is checked at the model's valve seat, which on Table 2's
    stem comes 1.4 ms before the armature lands (the free flight, with no seat time, is
    checked at its landing). A latest_seat_deg just after the closing's seat but before
    its landing therefore passes, and one just before the seat does not."""
    from dataclasses import replace
    from emva_ros.core.actuator import describe
    from emva_ros.core.reference import EngineSettings, for_actuator, timing_problem
    ctl = ValveController(paper, law='pid')
    opening, closing = ctl.law.times(1), ctl.law.times(-1)
    assert closing.lead < closing.seat < closing.landing - 1e-3
    engine = for_actuator(EngineSettings(), describe(paper))
    rpm = 3000.0
    deg = 6.0 * rpm
    seat_deg = engine.close_deg + (closing.seat - closing.lead) * deg
    for margin, fits in ((+1.0, True), (-1.0, False)):
        e = replace(engine, latest_seat_deg=seat_deg + margin)
        why = timing_problem(e, describe(paper), rpm, opening=opening, closing=closing)
        assert (why is None) == fits, why


@pytest.mark.parametrize('rpm', [600.0, 3000.0])
def test_the_lift_crosses_half_within_half_a_period_of_its_angle(paper, rpm):
    """With its exact model and true state the release is timed on the control period's
    grid, so the 50 % crossing comes within half a period of crank angle (0.18 deg at
    600 rpm, 0.9 at 3000) of the requested angle, early or late. The detector scores the
    lift at the crank angle of the same instant: paired with the reference of the
    period's start it read every event one period (0.36 / 1.8 deg) early."""
    sim = bench(paper, 'pid', EngineSettings(rpm=rpm), sensing='oracle')
    events = sim.run(cycles_duration(4, rpm)).events[2:]
    assert len(events) >= 5 and not any(e.missed for e in events)
    half_period_deg = 0.5 * 6.0 * rpm * sim.plant.period
    for e in events:
        assert abs(e.timing_error_deg) < half_period_deg, (e.kind, e.timing_error_deg)


def test_a_higher_landing_goal_plans_shorter_flights_that_fit_more_speeds(paper):
    """plan_landing_goal trades softness for time: at the default (out of reach on this
    actuator) the opening plan is the softest found; at the paper's 0.23 m/s it lands
    its model harder but sooner, still within the goal. With the soft plans alone the
    default event does not fit at 5000 rpm (at 4500 before the plan search left out
    profiles that stall: the softest opening then took 8.7 ms, 8.3 now); with the quick
    plans (plan_quick_goal, on by default) flown where the soft ones do not fit, it
    does, and at 3000 rpm the soft plans are still the ones flown."""
    from emva_ros.core.actuator import describe
    from emva_ros.core.reference import for_actuator
    engine = for_actuator(EngineSettings(), describe(paper))
    soft = ValveController(paper, ControllerSettings(plan_quick_goal=0.0), law='pid')
    quick = ValveController(paper, ControllerSettings(plan_landing_goal=0.23), law='pid')
    s, q = soft.law.plan(+1), quick.law.plan(+1)
    assert s.landing_speed > soft.settings.plan_landing_goal  # the goal is out of reach
    assert s.landing_speed < q.landing_speed <= 0.23
    assert q.duration < s.duration - 5e-4
    assert soft.timing_problem(engine, 5000.0) is not None
    scheduled = ValveController(paper, law='pid')
    assert scheduled.timing_problem(engine, 5000.0) is None
    args = (engine.open_deg, engine.close_deg)
    assert not scheduled.law.quick_for(*args, 3000.0) and scheduled.law.quick_for(*args, 4500.0)
    assert scheduled.law.plan(+1, quick=False).table == s.table
    # the quick set comes from the finer, probed search (quick_profile): no later
    assert scheduled.law.plan(+1, quick=True).duration <= q.duration


def test_a_quick_plan_still_lands_within_its_goal_with_a_pull_the_model_lacks(paper):
    """The quick plans are the earliest profiles on the search's fine grid that land the
    model at or below plan_quick_goal with plan_quick_probe N more and less pull on the
    armature too, not the earliest at the nominal pull, which sits next to a stall. On
    the paper's actuator the quick opening then lands within 7 ms of its release (the
    coarse search's choice: 7.6 ms)."""
    from emva_ros.core import plan as fp
    ctl = ValveController(paper, law='feedforward')
    goal = ctl.settings.plan_quick_goal
    s = fp.plan_settings(replace(ctl.settings, plan_landing_goal=goal), quick=True)
    for d in (1, -1):
        q = ctl.law.plan(d, quick=True)
        assert q.landing_speed <= goal
        for pull in (-s.plan_quick_probe, s.plan_quick_probe):
            landing = fp._fly(paper, d, s, ctl.period, q.flux, q.ramp_time, q.soft_flux,
                              pull)[0]
            assert landing <= goal, (d, pull, landing)
    assert ctl.law.plan(1, quick=True).duration < 7e-3


def test_the_quick_plans_bring_the_6000_rpm_closings_nearer_their_angle(paper):
    """At 6000 rpm without the closing's retard (close_retard 0) the soft plans' opening
    lands too late for the closing to be released on time: the closings come 40-65 deg
    late. The quick plans, flown there by default, halve that, with no failed catch.
    (The soft plans there fail one opening of these on this noise seed, 1 of 8 seeds
    measured, with PID's catch guard; none without it: the soft opening's plan stops its
    model 0.17 mm from the face for 0.3 ms and creeps in, the feedback follows it into
    the stall, and the closing's release comes before the contact. Measured, not
    mended.)"""
    import statistics
    late = {}
    for q in (0.0, 0.23):
        sim = bench(paper, 'pid', EngineSettings(rpm=6000.0, close_retard=0.0),
                    settings=ControllerSettings(plan_quick_goal=q))
        trace = sim.run(cycles_duration(8, 6000.0))
        events = [e for e in trace.events if e.cycle >= 3]
        assert events and (q == 0.0 or not any(e.missed for e in events))
        assert sim.controller.law.quick == (q > 0.0)
        late[q] = statistics.median(e.timing_error_deg for e in events if e.kind == 'closing')
    assert late[0.0] > 30.0 and late[0.23] < 0.6 * late[0.0]


def test_the_closings_retard_puts_the_5000_rpm_valve_event_on_time(paper):
    """At 5000 rpm the default closing without its retard (230 deg) is released soon
    after the quick plans' opening has landed, while the armature still rebounds and the
    holding coil's flux still rises; through the sensors the release comes 0.1-0.2 ms
    sooner than on the true state (an estimated flux 1-2 mWb off in eq 6) and the plan's
    re-timing at motion start, misled by the rebound, runs the flight ahead: the closings
    come about 4-6 deg early (+1.7 on the true state). With the retard (256 deg there) the
    armature has rested: every event through the sensors is within 3 deg of its angle,
    none missed. The lead as predicted (lead_learning off: learnt, the advance takes
    most of the early closings away, median -1.1 deg without the retard)."""
    import statistics
    errors = {}
    for retard in (0.0, EngineSettings().close_retard):
        sim = bench(paper, 'pid', EngineSettings(rpm=5000.0, close_retard=retard),
                    settings=ControllerSettings(lead_learning=0.0))
        events = [e for e in sim.run(cycles_duration(8, 5000.0)).events if e.cycle >= 3]
        assert len(events) >= 8 and not any(e.missed for e in events)
        errors[retard] = [e.timing_error_deg for e in events]
        closings = [e.timing_error_deg for e in events if e.kind == 'closing']
        if retard == 0.0:
            assert statistics.median(closings) < -3.0
    assert max(map(abs, errors[EngineSettings().close_retard])) < 3.0


def test_a_speed_change_switches_the_plans_between_flights_only(paper):
    """The engine speeds up from 3000 to 6000 rpm (2e5 rpm/s) while the valve runs: the
    law goes from its soft to its quick plans, the set never changes within a flight, and
    no catch fails. Measured over sensor-noise seeds 0-7: the opening at about 4660 rpm
    stalls 0.18 mm out (its soft plan stops the model there) and creeps in; the closing
    due then waited for a contact band, not a contact, and PID lost the catch on 3 of 8
    seeds (2 without its catch guard). Waiting for the contact: 1 of 8 with the guard or
    without (seed 5; LQR 1 of 8, its estimate crossing the face 3 um early; the plan alone
    and learning none)."""
    sim = bench(paper, 'pid', EngineSettings(rpm=3000.0))
    sim.run(cycles_duration(3, 3000.0))
    sim.reference.update(rpm=6000.0, rpm_ramp=2e5)
    law, seen = sim.controller.law, []
    for _ in range(int(round(cycles_duration(6, 4500.0) / sim.plant.period))):
        in_flight = sim.controller.flight is not None
        sim.step()
        seen.append((in_flight and sim.controller.flight is not None, law.quick))
    assert not seen[0][1] and seen[-1][1]
    assert all(a[1] == b[1] for a, b in zip(seen, seen[1:]) if b[0])
    assert not any(e.missed for e in sim.trace.events)


def test_the_plans_profiles_cannot_land_and_seat_softly_at_once(paper):
    """Issue 13's soft-seating finding (tools/seating.py): among the plans' catch-flux
    profiles (constant flux, then the soft-capture flux) flown on the nominal model, every
    closing that lands the armature at <= 0.25 m/s seats the valve at >= 1.5 m/s, and the
    softest seating (< 0.3 m/s) costs a landing of >= 0.85 m/s: after the seat the
    constant capture flux accelerates the armature over its last 0.9 mm. (The seated
    plans, plan_seating_goal, fly that part on a speed reference instead.) If this fails,
    the model or the family changed: revisit the seating paragraph of docs/results.md."""
    from emva_ros.core import plan
    from emva_ros.tools import seating
    s = plan.plan_settings(ValveController(paper, ControllerSettings(), law='pid').settings)
    rows = seating.two_stage(paper, s)
    soft_landing = [r for r in rows if r[0] <= 0.25]
    soft_seating = [r for r in rows if r[1] < 0.3]
    assert soft_landing and soft_seating
    assert min(r[1] for r in soft_landing) >= 1.5
    assert min(r[0] for r in soft_seating) >= 0.85


def test_the_seated_family_lands_and_seats_softly_at_once(paper):
    """The seated closings' family (tools/seating.py): a late catch-flux ramp, then the
    armature flown into its face, has closings on the nominal model that land at or
    below 0.2 m/s and seat at or below 0.1 m/s (0.16 / 0.085 m/s: the creep ends at
    plan.CREEP_LANDING, 0.15 m/s), where among the plans' profiles every landing at or
    below 0.25 m/s seats at 1.5 m/s or more."""
    from emva_ros.core import plan
    from emva_ros.tools import seating
    s = plan.plan_settings(ValveController(paper, ControllerSettings(), law='pid').settings)
    rows = seating.seated(paper, s)
    assert any(land <= 0.2 and seat <= 0.1 for land, seat, _, _ in rows)


def test_a_seated_closing_plan_seats_and_lands_its_model_softly(paper):
    """plan_seating_goal: the closing planned for the seat too (a late catch-flux ramp,
    then the armature flown into its face) seats the model's valve at or below the goal,
    lands its armature softly within the seated window, and reaches the seat later than
    the default closing (1.4 ms on the paper's actuator: the valve's last part of the
    closing slows down) but no later than the default closing's armature lands."""
    from emva_ros.core.plan import SEATED_WINDOW
    default = ValveController(paper, law='pid')
    seated = ValveController(paper, ControllerSettings(plan_seating_goal=0.2), law='pid')
    plan, base = seated.law.plan(-1), default.law.plan(-1)
    assert base.fluxes is None and base.seating_speed is None
    assert plan.fluxes is not None and len(plan.fluxes) == len(plan.table) - 1  # + landing
    assert plan.seating_speed <= 0.2
    assert plan.landing_speed <= 0.2
    assert plan.seat_time < plan.duration <= SEATED_WINDOW * seated.settings.plan_max_time
    assert base.seat_time < plan.seat_time <= base.duration
    assert seated.law.timeout(-1) == SEATED_WINDOW * seated.law.timeout(+1)
    assert seated.law.plan(+1).fluxes is None  # an opening has no seat to plan for


def test_pid_seats_the_valve_softly_through_the_sensors_with_a_seated_plan(paper):
    """On the nominal actuator at 3000 rpm, through the sensors, PID with the seated
    closings (plan_seating_goal 0.2, the plan flown alone until the estimated valve
    seats) seats the valve below 0.3 m/s where the default plans seat it above 1.5 m/s,
    and lands the armature below 0.5 m/s, without a failed catch (docs/robustness.md,
    seating: p95 seating 0.08, landing 0.32 m/s)."""
    settings = ControllerSettings(plan_seating_goal=0.2)
    events = bench(paper, 'pid', settings=settings).run(cycles_duration(8, 3000.0)).events
    closings = [e for e in events[2:] if e.kind == 'closing']
    assert len(closings) >= 6
    assert not [e.failure for e in events if e.missed]
    assert max(e.seating_velocity for e in closings) < 0.3
    assert max(e.landing_velocity for e in events[2:]) < 0.5


def test_without_lash_a_hard_seat_knocks_the_armature_back_a_soft_one_does_not(paper):
    """With no lash (the paper has none; the plant file's 0.1 mm is an engineering
    choice) the default closing seats the valve at about 1.65 m/s; the valve rebounds
    about 0.26 mm off its seat and its stem, with no lash to take it up, strikes the
    armature 0.03 mm from its face and throws it back (a failed catch through the
    sensors). The seated closings bring the valve in slowly: no rebound to speak of, and
    every closing caught."""
    p = paper.replace(mechanics={'lash': 0.0})

    def run(settings):
        sim = bench(p, 'pid', settings=settings)
        trace = sim.run(cycles_duration(6, 3000.0))
        return trace, [e for e in trace.events[2:] if e.kind == 'closing']
    trace, closings = run(ControllerSettings())
    failed = [e for e in closings if e.missed]
    assert failed and min(e.seating_velocity for e in closings) > 1.5
    e = failed[0]
    assert any(i.surface == 'stem' and e.seating_time < i.time < e.arrival_time
               for i in trace.impacts)  # the rebounding valve strikes the armature
    _, closings = run(ControllerSettings(plan_seating_goal=0.2))
    assert len(closings) >= 4 and not [e.failure for e in closings if e.missed]
    assert max(e.seating_velocity for e in closings) < 0.3


def test_learning_finds_the_pull_a_seated_closing_lacks(paper):
    """A +40 N valve force the model lacks stops a seated closing short of its seat (the
    plan reaches it at the edge of a stall). PID flies the plan alone until the seat, so
    every closing fails; the learning law adds learning.seat_step after each closing
    that passes the plan's seat late or not at all, then trims the pull from the
    estimated approach speed there: within 12 cycles it has learned more than 15 N and
    its last closings are caught, the valve seating below 0.6 m/s (the default plans
    seat it at 1.4 m/s under this force)."""
    pushed = paper.replace(loads={'disturbance_force': 40.0})
    settings = ControllerSettings(plan_seating_goal=0.2)
    pid = bench(pushed, 'pid', model=paper, settings=settings)
    pid_closings = [e for e in pid.run(cycles_duration(4, 3000.0)).events
                    if e.kind == 'closing']
    assert pid_closings and all(e.missed for e in pid_closings)
    sim = bench(pushed, 'learning', model=paper, settings=settings)
    closings = [e for e in sim.run(cycles_duration(12, 3000.0)).events
                if e.kind == 'closing']
    assert closings[0].missed
    assert sim.controller.law.state()['seat_pull_closing_n'] > 15.0
    last = closings[-5:]
    assert sum(e.missed for e in last) <= 1
    assert max(e.seating_velocity for e in last) < 0.6


def test_a_stiffer_stem_seats_the_valve_softly_with_the_same_laws(paper):
    """Why the valve seats at about 1.7 m/s (config/studies/stem.yaml): Table 2's stem
    (k_m = 250 kN/m) is compressed 1.6 mm by the preload, so the valve meets its seat with
    the armature still about 0.9 mm from its face, at the flight's speed. Ten times that
    stiffness (the design changed, so the controller's model and plans follow) brings the
    contact to 0.14 mm of the face: the same PID, through the sensors, seats the valve
    below 0.6 m/s (0.39 in the study) and still lands the armature at a fifth of the
    open loop's 1.6 m/s (worst of 8 landings 0.31 m/s since the plan search leaves out
    profiles that stall; below 0.3 before)."""
    from emva_ros.core.flight import ValveGeometry
    stiff = paper.replace(mechanics={'k_m': 10.0 * paper.mechanics.k_m})
    closing_gap = {}
    for name, p in (('paper', paper), ('stiff', stiff)):
        g = ValveGeometry(p)
        closing_gap[name] = g.half + g.x_at_lift(0.0)  # armature gap at seat contact [m]
    assert closing_gap['paper'] > 8e-4 > 2e-4 > closing_gap['stiff']
    seat, land = {}, {}
    for name, p in (('paper', paper), ('stiff', stiff)):
        events = bench(p, 'pid').run(cycles_duration(6, 3000.0)).events[2:]
        closings = [e for e in events if e.kind == 'closing']
        assert closings and not [e.failure for e in events if e.missed]
        seat[name] = max(e.seating_velocity for e in closings)
        land[name] = max(e.landing_velocity for e in events)
    assert seat['paper'] > 1.5
    assert seat['stiff'] < 0.6
    assert land['stiff'] < 0.35


def test_a_release_from_a_fresh_landing_is_predicted_sooner(paper, monkeypatch):
    """At 4500 rpm with the soft plans alone (plan_quick_goal 0) the closing is
    released as soon as the opening lands, while the holding coil still carries the catch
    flux (below the settled hold flux): its armature starts sooner than from a settled
    hold. The sequencer predicts that shift from the holding coil's flux (eq 6 at
    -supply), zero at a settled hold. On the true state the closings' median timing error
    falls from 12.3 deg (the settled-hold lead alone) to 1.2; through the sensors, 4 noise
    seeds pooled, from 7.8 to 2.7 (one seed alone is too few: at seed 0 the shift's
    median was 5.1 against 4.6 without, at seeds 1-3 2.0-4.1 against 7.7-11.2; PID's
    catch guard 1): the estimated flux at a fresh landing is a few mWb off, so the shift
    (at about 0.036 ms per mWb) is often lost in its deadband. The prediction alone
    (lead_learning off: the learnt advance takes the rest away)."""
    import emva_ros.core.controller as controller
    ctl = ValveController(paper, law='pid')
    lam_hold = ctl.magnet.flux(ctl.settings.hold_current, 0.0)
    ctl.holding_flux = lam_hold
    assert ctl.release_shift(-1) == 0.0
    ctl.holding_flux = 0.7 * lam_hold
    shift = ctl.release_shift(-1)
    assert -ctl.law.times(-1).motion <= shift < -5.0 * ctl.period

    def closings(deadband, sensing='sensors', seeds=(0,)):
        monkeypatch.setattr(controller, 'SHIFT_DEADBAND', deadband)
        out = []
        for seed in seeds:
            events = bench(paper, 'pid', EngineSettings(rpm=4500.0, close_retard=0.0),
                           sensing=sensing, sensors=SensorSettings(seed=seed),
                           settings=ControllerSettings(plan_quick_goal=0.0,
                                                       lead_learning=0.0)).run(
                cycles_duration(12, 4500.0)).events[8:]
            out += [e for e in events if e.kind == 'closing']
        return out
    def median_error(events):
        errors = sorted(abs(e.timing_error_deg) for e in events if not e.missed)
        assert len(errors) >= 4
        return errors[len(errors) // 2]
    deadband = controller.SHIFT_DEADBAND
    true_settled = median_error(closings(float('inf'), 'oracle'))
    assert median_error(closings(deadband, 'oracle')) < 0.5 * true_settled
    seeds = range(4)  # through the sensors the shift is noisy: 4 noise seeds pooled
    assert median_error(closings(deadband, seeds=seeds)) < \
        median_error(closings(float('inf'), seeds=seeds))


@pytest.mark.parametrize('law', ('pid', 'lqr', 'learning'))
def test_every_feedback_law_learns_its_release_advance_from_the_lead_error(paper, law):
    """At 6000 rpm the closing is released 0.5 ms after the opening lands, onto an
    armature still rebounding; the model's lead is a settled flight's. With a hold that
    pumps the rebound (``hold.rebound`` 0) the closings come 6-7 deg early through the
    sensors (median over cycles 8-16, nominal actuator) for every law. Taking a fifth of
    each flight's lead error (the estimated valve's 50 % crossing against the lead
    predicted at the release) into the release advance (lead_learning) at least halves it
    (PID 6.1 -> 1.8, LQR 5.4 -> 1.0, learning 5.5 -> 2.2 deg), without a failed catch.
    With the default rebound hold (PID 6.9 -> 2.6, LQR 6.2 -> 2.0, learning 5.2 -> 2.7
    deg, measured) learning still takes it down. The error is measured against the
    predicted lead, not the requested instant: the release falls on a control period
    (3.6 deg here), and the rounding learnt as well walked the release a period to and
    fro."""
    import statistics
    for hold in (0.0, ControllerSettings().hold_rebound):
        median = {}
        for rate in (0.0, 0.2):
            sim = bench(paper, law, EngineSettings(rpm=6000.0),
                        settings=ControllerSettings(lead_learning=rate, hold_rebound=hold))
            events = [e for e in sim.run(cycles_duration(16, 6000.0)).events
                      if e.cycle >= 8]
            closings = [abs(e.timing_error_deg) for e in events if e.kind == 'closing']
            median[rate] = statistics.median(closings)
            if rate:
                assert not any(e.missed for e in events)
                law_ = sim.controller.law
                early = -5e-5 if hold == 0.0 else 0.0  # s: released later, it was early
                assert law_.advance_at(-1, 6000.0) < early
                assert law_.advance_at(-1, 3000.0) == 0.0  # learnt at 6000 rpm only
        if hold == 0.0:
            assert median[0.0] > 5.0 and median[0.2] < 0.5 * median[0.0], median
        else:
            assert median[0.2] < median[0.0], (hold, median)


def test_a_flights_50_percent_crossing_is_the_estimated_valves(paper):
    """What the release advance learns from: each timed flight's 50 % crossing as the
    controller estimates it, from the observer's valve (the events score the valve's
    lift). At 6000 rpm through the sensors, nominal actuator, it matches the true valve's
    within 0.3 crank degrees on average (measured: openings -0.01, std 0.30; closings
    -0.04, std 0.22). The armature's crossing plus the plan's stem lag behind it, learnt
    from before, came 0.87 deg early on the closings (the valve ringing on its stem after
    the opening's landing), and on 8 drawn actuators scattered more (openings std 1.4 deg
    against 0.9; measured offline)."""
    import statistics
    sim = bench(paper, 'pid', EngineSettings(rpm=6000.0))
    trace = sim.run(cycles_duration(12, 6000.0))
    flights = [f for _, f in trace.flights if f.t_event is not None]
    gaps = {'opening': [], 'closing': []}
    for e in trace.events:
        if e.cycle >= 4 and e.t50 is not None:
            f = min(flights, key=lambda f: abs(f.t_event - e.t50))
            gaps[e.kind].append((f.t50 - e.t50) * 6.0 * 6000.0)  # crank degrees
    for kind, deg in gaps.items():
        assert len(deg) >= 6 and abs(statistics.mean(deg)) < 0.3, (kind, deg)
        assert statistics.pstdev(deg) < 0.6, (kind, deg)


def test_the_learnt_advance_is_a_map_over_engine_speed(paper):
    """A flight's lead error moves the advance at its engine speed by lead_learning of
    it, through the two breakpoints around that speed, and leaves the others."""
    from emva_ros.core.flight import Flight
    from emva_ros.core.laws import ADVANCE_RPM
    law = ValveController(paper, law='pid').law
    lead, error = 3.5e-3, -1.5e-4  # the closing's 50 % came 0.15 ms before predicted

    def fly(rpm):
        f = Flight(0.0, -1, t_event=lead, lead=lead, rpm=rpm, on_time=True, captured=True)
        f.t50 = lead + error  # the estimated valve's 50 % crossing
        law.finish(f)
    fly(6000.0)
    assert law.advance_at(-1, 6000.0) == pytest.approx(0.2 * error)
    assert law.advance_at(-1, 3000.0) == 0.0 and law.advance_at(1, 6000.0) == 0.0
    before = law.advance_at(-1, 5750.0)  # half the way from 5500 rpm's 0 to 6000's
    assert before == pytest.approx(0.1 * error)
    fly(5750.0)  # between breakpoints: the map there moves by the step
    assert law.advance_at(-1, 5750.0) == pytest.approx(before + 0.2 * error)
    assert 5500.0 in ADVANCE_RPM and law.advance_at(-1, 5000.0) == 0.0
    untimed = Flight(0.0, -1, rpm=3000.0, captured=True)  # no reference: nothing learnt
    untimed.t50 = 1e-3
    law.finish(untimed)
    assert law.advance_at(-1, 3000.0) == 0.0


def test_a_run_split_in_parts_scores_what_one_run_scores(paper):
    """``Simulation.run`` ends its events with the record in progress as it would close
    then; split a run where a transition is in flight and that record is provisional,
    not a failed catch: the next part goes on with it. (Closed for good at each part's
    end, a flight in progress scored as 'no contact' and the next record as a flight
    'moved away from the target face': two false failures.)"""
    whole = bench(paper, 'pid', EngineSettings(rpm=6000.0)).run(1200 * 1e-4).events
    split = bench(paper, 'pid', EngineSettings(rpm=6000.0))
    parts = [37, 101, 13, 250, 0, 7, 92, 37, 101, 13, 250, 7]
    for n in parts + [1200 - sum(parts)]:
        events = split.run(n * 1e-4).events
    assert len(events) == len(whole) >= 11 and not any(e.missed for e in whole)
    assert [e.as_dict() for e in events] == [e.as_dict() for e in whole]


def test_a_release_within_the_control_period_takes_its_rounding_off_the_timing(paper):
    """A release falls on a control period: up to half of one (0.9 crank deg at 3000
    rpm) off its instant, and the timing errors spread over that (PID, nominal, sensors,
    cycles 3-10: up to about 0.4 deg, median 0.21). With release_subperiod the holding
    coil is held over the fraction of the period before the instant (its two voltages
    mixed, as a PWM duty): median 0.25 -> 0.07 deg, none missed, the worst 0.38 -> 0.26
    deg (0.23 before the plan search left out profiles that stall, 0.20 before the
    rebound hold was the default; this test asserted the worst below 0.6 times the
    rounded one's then, below 0.25 deg until the stall rule: the worst are closings,
    -0.26 deg at cycles 5 and 9, whose error alternates in sign: measured, not mended)."""
    import statistics
    worst, median = {}, {}
    for sub in (False, True):
        sim = bench(paper, 'pid', EngineSettings(rpm=3000.0),
                    settings=ControllerSettings(release_subperiod=sub))
        events = [e for e in sim.run(cycles_duration(10, 3000.0)).events if e.cycle >= 3]
        assert len(events) >= 14 and not any(e.missed for e in events)
        errors = [abs(e.timing_error_deg) for e in events]
        worst[sub], median[sub] = max(errors), statistics.median(errors)
    assert worst[False] > 0.3 and median[True] < 0.5 * median[False], (worst, median)
    assert worst[True] < worst[False], worst


def test_a_stint_at_6000_rpm_leaves_the_3000_rpm_timing_as_it_was(paper):
    """3000 rpm, up to 6000 (1e5 rpm/s) for 20 cycles, where the closings' advance
    learns about -0.16 ms, and back: with the advance one number the first closings
    back at 3000 rpm came 1.6-3.8 deg late until it was learnt again (PID, nominal,
    sensors); as a map over the speed they are on time at once (within 1.1 deg, from
    the first), none missed on the way."""
    sim = bench(paper, 'pid', EngineSettings(rpm=3000.0))
    sim.run(cycles_duration(6, 3000.0))
    sim.reference.update(rpm=6000.0, rpm_ramp=1e5)
    sim.run(cycles_duration(20, 6000.0))
    assert sim.controller.law.advance_at(-1, 6000.0) < -1e-4
    sim.reference.update(rpm=3000.0, rpm_ramp=1e5)
    back = sim.plant.t
    sim.run(cycles_duration(6, 3000.0))
    assert not any(e.missed for e in sim.trace.events)
    # the closings flown on the way back and at 3000 rpm (the first after the update is
    # still at 6000)
    closings = [e for e in sim.trace.events if e.kind == 'closing' and e.t50 is not None
                and e.t50 > back and e.rpm < 4500.0]
    assert len(closings) >= 5
    assert max(abs(e.timing_error_deg) for e in closings) < 1.5


def test_a_rebound_at_the_release_is_not_a_stall_the_learning_law_gives_speed_for(paper):
    """Above about 4000 rpm a transition is released soon after the last one landed,
    while the armature still rebounds on its face; the estimate moving away there is not
    a flight falling back short of its target (a turn-back counts past mid-stroke only).
    Counted as one, it made the learning law give back approach speed after about every
    other flight, and at 6000 rpm land ever harder (median 0.55 m/s over the last 12
    landings of 14 cycles); now its landings there stay near its 0.23 m/s target
    (median 0.24, none above 0.47 with the probed quick plans; 0.2 and 0.45 with the
    coarse search's, which landed later and softer on this actuator)."""
    import statistics
    sim = bench(paper, 'learning', EngineSettings(rpm=6000.0, close_retard=0.0))
    events = sim.run(cycles_duration(14, 6000.0)).events
    late = [e.landing_velocity for e in events[-12:]]
    assert not any(e.missed for e in events[-12:])
    assert statistics.median(late) < 0.3 and max(late) < 0.5
    assert not any(f.turned_back for _, f in sim.trace.flights[-12:])


def test_a_sagging_supply_is_compensated_from_its_measurement(paper):
    """The law's supply map (flown on its model): no delay at the model's supply, later
    the lower the supply. At 80 % supply the nominal actuator's releases come later than
    the leads flown at 24 V predict: LQR through the sensors opens about 5 crank deg late
    at 3000 rpm when the measured supply is withheld from the controller, and within 1
    deg when the controller compensates its leads by the measured supply. The leads as
    predicted (lead_learning off: learnt, the advance takes a withheld supply's delay
    down to about 1.7 deg in these cycles)."""
    import math

    from emva_ros.core.faults import Faults
    ctl = ValveController(paper, law='lqr')
    volts, delays, _ = ctl.law.supply_maps[(1, False)]
    nominal = paper.coil.supply_voltage
    assert delays[list(volts).index(nominal)] == 0.0
    assert all(a > b for a, b in zip(delays, delays[1:]))  # a lower supply flies later

    def openings(withheld):
        sim = bench(paper, 'lqr', EngineSettings(rpm=3000.0),
                    settings=ControllerSettings(lead_learning=0.0))
        sim.plant.faults = Faults(supply_scale=0.8)
        if withheld:
            estimate = sim.estimate
            sim.estimate = lambda: estimate()._replace(supply=math.nan)
        events = sim.run(cycles_duration(8, 3000.0)).events[4:]
        errors = sorted(e.timing_error_deg for e in events
                        if e.kind == 'opening' and not e.missed)
        assert len(errors) >= 3
        return errors[len(errors) // 2]
    assert openings(withheld=True) > 3.0
    assert abs(openings(withheld=False)) < 1.0


def test_on_a_sagging_supply_the_plans_ramp_comes_sooner(paper):
    """At 70 % supply the catching coil's flux rises more slowly than the plan's and the
    armature arrives late and slow: PID through the sensors without its catch guard turns
    every opening back short of the face with the plan's ramp where the model's supply
    put it (with the guard, its default, none; at 80 % 1 of 6 without the guard since
    the plan search leaves out profiles that stall, all 6 before: measured). With the
    ramp advanced by the supply map (flown on the model at the measured supply) every
    opening lands, with the guard or without (worst 0.35 m/s at 70 %, 0.24 at 80 %)."""
    from emva_ros.core.faults import Faults
    sm = ValveController(paper, law='pid').law.supply_maps[(1, False)]
    sagged = float(sm.ramp_leads[list(sm.volts).index(0.7 * paper.coil.supply_voltage)])
    assert sagged > 0.0 and sm.ramp_leads[-1] == 0.0  # none at or above the model's

    def openings(schedule, guard):
        sim = bench(paper, 'pid', EngineSettings(rpm=3000.0), settings=ControllerSettings(
            plan_supply_schedule=schedule, pid_catch_guard=guard))
        sim.plant.faults = Faults(supply_scale=0.7)
        events = sim.run(cycles_duration(8, 3000.0)).events[4:]
        return [e for e in events if e.kind == 'opening']
    unscheduled = openings(False, 0.0)
    assert len(unscheduled) >= 3 and all(e.failure for e in unscheduled)
    for guard in (0.0, ControllerSettings().pid_catch_guard):
        scheduled = openings(True, guard)
        assert len(scheduled) >= 3 and not any(e.failure for e in scheduled)
        assert max(e.landing_velocity for e in scheduled) < 0.4


def test_a_bounce_on_the_face_ends_the_flight_so_the_next_release_is_on_time(paper):
    """At 6000 rpm the closing is released 0.2-0.6 ms after the opening's landing. On the
    true state a landing can bounce with every contact between two control periods (20-60
    um rebounds, no sample at gap < 0): the flight then ran on to its timeout and the
    closing of the fifth cycle came 2.1 ms (75 deg) late. An armature within CONTACT_BAND
    of the face, with the closing due, ends the flight as a catch: no release waits for a
    timeout (that is at least 2 ms, 72 deg, late). (Up to 11 deg remain: a release waiting
    on the holding flux that rises through the release shift's deadband, whose step then
    moves it 0.2 ms sooner at once.)"""
    sim = bench(paper, 'lqr', EngineSettings(rpm=6000.0), sensing='oracle')
    trace = sim.run(cycles_duration(8, 6000.0))
    assert len(trace.flights) >= 14 and all(f.captured for _, f in trace.flights)
    events = [e for e in trace.events if e.cycle >= 2]
    assert len(events) >= 12 and max(abs(e.timing_error_deg) for e in events) < 15.0


def test_the_catch_guard_catches_where_pid_flights_stall(paper):
    """On a drawn actuator (seed 4, the controller on the nominal model) every PID opening
    stalls short of the face at 3000 rpm without the catch guard; with it (half of it, or
    PID's default ``pid.catch_guard`` 1) the pull that gives back the kinetic energy
    missing against the plan catches every one."""
    from emva_ros.core.spread import load_design
    design = load_design('paper.yaml')
    missed = {}
    for guard in (0.0, 0.5, 1.0):
        sim = bench(design.instance(4), 'pid', model=design.nominal,
                    settings=ControllerSettings(pid_catch_guard=guard))
        events = sim.run(cycles_duration(4, 3000.0)).events
        missed[guard] = sum(e.missed for e in events if e.kind == 'opening')
    assert missed[0.0] >= 3 and missed[0.5] == 0 and missed[1.0] == 0
    assert ControllerSettings().pid_catch_guard == 1.0


@pytest.fixture
def stalling_plans(monkeypatch):
    """The plan search without its stall rule (``plan.STALL_SPEED``): the soft opening
    is the softest profile, which stops its model armature 0.17 mm out (the search's
    choice before the rule, and still where no profile lands without a stall). The plan
    caches are cleared before and after."""
    from emva_ros.core import laws, plan
    caches = (plan._coarse, plan._plan, laws.plan_supply_map)
    for cache in caches:
        cache.cache_clear()
    monkeypatch.setattr(plan, 'STALL_SPEED', -1.0)
    yield
    monkeypatch.undo()
    for cache in caches:
        cache.cache_clear()


def test_the_catch_floor_keeps_lqr_from_braking_a_flight_into_a_turn_back(paper,
                                                                          stalling_plans):
    """+40 N on the armature, LQR, 3000 rpm, through the sensors, on a soft opening that
    stalls (``stalling_plans``): without ``catch_floor`` its feedback brakes the openings
    by taking the catching coil's pull away near the face, and the springs turn 3 of 9
    back short of it (measured); keeping 0.8 of the plan's pull within 0.5 mm catches
    every one. On the plans the search makes now the floor changed nothing measured: +-40
    N on the armature, and 80 / 100 % supply x -40, 0, +40 N on the valve, 10 cycles each
    (the page's catch_floor study measures it on the factors' conditions)."""
    failed = {floor: sum(e.missed for e in _disturbed(
        paper, 'lqr', 40.0, ControllerSettings(catch_floor=floor))) for floor in (0.0, 0.8)}
    assert failed[0.0] >= 2 and failed[0.8] == 0
    assert ControllerSettings().catch_floor == 0.8


def test_the_catch_guard_adds_pull_only_behind_the_plan(paper):
    """The guard's pull is M (v_plan^2 - (v + GUARD_BAND)^2) / (2 gap) toward the face
    when the armature is slower than its plan there by more than GUARD_BAND, nothing
    otherwise, nor within GUARD_GAP of the face."""
    from emva_ros.core.flight import Measurement
    from emva_ros.core.laws import GUARD_BAND, GUARD_GAP, PidLaw
    law = PidLaw(paper, ControllerSettings(pid_catch_guard=1.0), 1e-4)
    half, mass = law.model.half, paper.mechanics.m_a + paper.mechanics.m_v
    x = half - 1e-3  # 1 mm from the lower face, opening
    row = (x, 1.0, 0.0, 0.0, 0.5)
    slow = Measurement(0.0, x, 0.0, 0.6, 0.0, 0.0, 0.0, 0.0, 0.0)
    near = Measurement(0.0, x, 0.0, 1.0 - 0.5 * GUARD_BAND, 0.0, 0.0, 0.0, 0.0, 0.0)
    fast = Measurement(0.0, x, 0.0, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0)
    v = 0.6 + GUARD_BAND
    assert law.energy_pull(slow, row, +1) == pytest.approx(mass * (1.0 - v * v) / 2e-3)
    assert law.energy_pull(near, row, +1) == 0.0
    assert law.energy_pull(fast, row, +1) == 0.0
    x = half - 0.9 * GUARD_GAP
    near_face = Measurement(0.0, x, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert law.energy_pull(near_face, (x, 1.0, 0.0, 0.0, 0.9), +1) == 0.0


def test_a_rebounding_hold_keeps_its_flux_instead_of_raising_it(paper):
    """``hold.rebound``: a held armature seen on its face, then estimated 0.1 mm off it,
    has its holding flux kept (the coil voltage only carries R i), or raised to the floor
    (0.85 of the hold flux) if it is below; off, or before the hold has seen the armature
    on its face (a catch from short), the flux is driven up to the hold's."""
    from emva_ros.core.flight import Measurement
    ctl = ValveController(paper, ControllerSettings(hold_rebound=0.85), phase='closed')
    s, half, r = ctl.settings, ctl.half, paper.coil.resistance
    lam_hold = ctl.magnet.flux(s.hold_current + paper.magnet.pm_bias_current, 0.0)

    def volts(gap, flux, current=9.0, c=ctl):
        m = Measurement(0.0, gap - half, 0.0, 0.0, 0.0, current, 0.0, flux, 0.0)
        return c.step(m, False)[0]
    assert volts(1e-4, 0.95 * lam_hold) > r * 9.0  # not yet seen on the face: pulled in
    volts(0.0, lam_hold)  # on the face
    assert volts(1e-4, 0.95 * lam_hold) == pytest.approx(r * 9.0)
    below = volts(1e-4, 0.5 * lam_hold)
    assert below == pytest.approx(min(r * 9.0 + s.flux_beta * 0.35 * lam_hold / 1e-4,
                                      paper.coil.supply_voltage))
    off = ValveController(paper, ControllerSettings(hold_rebound=0.0), phase='closed')
    volts(0.0, lam_hold, c=off)
    assert volts(1e-4, 0.95 * lam_hold, c=off) > r * 9.0


def test_the_rebound_hold_softens_the_plans_re_contacts(paper):
    """The plan alone at 3000 rpm, nominal, through the sensors: its closings rebound and
    the hold, raising its flux meanwhile, brings them back harder than they landed
    (0.82 m/s p95 after 0.37 m/s landings, measured); with the rebound hold the hardest
    re-contact of the closings is at least a third softer, no catch fails and the
    landings are no harder."""
    worst, landed = {}, {}
    for g in (0.0, 0.85):
        sim = bench(paper, 'feedforward', settings=ControllerSettings(hold_rebound=g))
        closings = [e for e in sim.run(cycles_duration(8, 3000.0)).events
                    if e.kind == 'closing' and e.cycle >= 3]
        assert closings and not any(e.missed for e in closings)
        worst[g] = max(e.face_bounce_velocity for e in closings)
        landed[g] = max(e.landing_velocity for e in closings)
    assert worst[0.85] < (2 / 3) * worst[0.0]
    assert landed[0.85] < landed[0.0] + 0.05
