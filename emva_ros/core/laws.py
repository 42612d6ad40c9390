"""Flight laws: the catching coil's current demand during a transition.

* ``OpenLoopLaw``: a fixed catch current after a delay (the uncontrolled baseline);
* ``FeedForwardLaw``: the flight plan's flux profile alone (``core.plan``), on the plan's
  clock (re-timed once, when the armature starts to move);
* ``PidLaw``, ``LqrLaw``: the plan's flux as feed-forward plus feedback on the plan *along
  its path*: once the armature moves, the reference is the plan's state where the armature
  is (its speed, the valve's state), so an early or late release is not an error to fight
  and the feedback acts on speed; the integral of the speed error is the lag behind the
  plan's clock. Plus the cancellation of the observer's estimated force on the armature.
  Gains designed on the model by default (``gain_source: design``): the PID is a PI loop on
  the speed with crossover ``pid.bandwidth`` on the moving mass; the LQR is
  ``control.lqr`` on eq (23) with Bryson's rule (``lqr.position`` ... ``lqr.force``), the
  valve-speed gain dropped (that state is barely observable through the armature's
  sensor). Flux control takes the magnet's gap-dependent negative stiffness (G_1, eq 19)
  out of the loop (F = lambda^2 / 4 K_ka at a fixed flux), so one gain serves the whole
  stroke. The paper's gains (``gain_source: paper``) act in time, as eqs (28)-(30).
  Every gain is checked on the sampled model (one period of delay, the flux loop's lag)
  and refused if the loop would be unstable. Within ``FLOOR_GAP`` of the face the
  feedback may take away only part of the plan's pull (``catch_floor``).
* ``LearningLaw``: the LQR plus run-to-run learning from the controller's own estimates:
  a slowdown of the final approach from the estimated landing speed (and, for seated
  closings, a pull before the seat).

A feedback force is a pull toward the target face; magnets only attract, so a negative
total gives zero current. Every law predicts ``lead``: the delay from its release command
to 50 % lift on the model, by which the sequencer advances its commands; the plan laws
add to it the advance they learn from each flight's estimated lead (``lead_learning``).
"""
from __future__ import annotations

import functools
import math
from dataclasses import replace
from typing import Sequence

import control
import numpy as np

from emva_ros.core import linear
from emva_ros.core.events import crossing
from emva_ros.core.flight import (PAPER_LQR_GAIN, ControllerSettings, Flight,
                                  FlightLaw, Measurement, SupplyMap, ValveGeometry,
                                  measure)
from emva_ros.core.params import PlantParams
from emva_ros.core.plan import (MOTION, SEATED_WINDOW, FlightPlan, Row, _flight,
                                model_flight)
from emva_ros.core.reference import CYCLE_DEG, EngineSettings, FlightTimes


SUPPLY_MAP = (0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2)  # supply / the model's, at which a law's
#                                    flights are flown (supply_map; interpolated between)
RAMP_LEADS = (0.0, 1e-4, 2e-4, 3e-4, 5e-4, 8e-4)  # s: the plans' ramp advances tried there
ADVANCE_RPM = np.linspace(0.0, 8000.0, 17)  # rpm: breakpoints of the learnt release advance
# m: the catch guard gives back a missing energy no nearer the face than this: nearer, the
# speed estimate's noise against the plan's slow last approach made its pull (spread over
# this gap until now: dividing by the gap itself would make kilonewtons) land nominal
# closings harder (PID, 3000 rpm, 6 noise seeds: closing max 0.227 against 0.199 m/s),
# and on the pid_catch_guard study's conditions it failed 192 and 60 catches of 620 at
# 3000 and 6000 rpm against 186 and 54
GUARD_GAP = 3e-4
GUARD_BAND = 0.1  # m/s: the catch guard acts on a speed this far below the plan's: twice
#                   the speed estimate's noise in flight (0.05 m/s rms, default sensors)
FLOOR_GAP = 5e-4  # m: within this gap ``catch_floor`` keeps a share of the plan's pull
SEAT_BAND = 5e-5  # m: the estimated valve this close to its seat counts as seated
REST = EngineSettings().min_dwell  # s: the soft plans fit an event that leaves them this
#                                    rest between landing and release (the engine's default)


def flown_times(p: PlantParams, s: ControllerSettings, law: FlightLaw, period: float,
                direction: int) -> FlightTimes:
    """Fly ``law`` once on the model ``p``: its motion, 50 % lift, landing and (a closing)
    seat times [s] after the release command (the catch timeout where it does not get
    there)."""
    plant, ctl = model_flight(p, s, law, period, direction)
    geo = ValveGeometry(p)
    target = 'lower_pole' if direction > 0 else 'upper_pole'
    x0, motion, t50, seat = plant.y[0], None, None, math.nan
    before = 0.0  # how far the lift has come, the period before
    for k in range(int(round(s.catch_timeout / period))):
        impacts = plant.step(*ctl.step(measure(plant), direction > 0))
        t = (k + 1) * period
        if motion is None and direction * (plant.y[0] - x0) >= MOTION:
            motion = t
        lift = geo.lift_of(plant.y[1])
        come = lift if direction > 0 else 1.0 - lift
        if t50 is None and come >= 0.5:  # between the samples, as the events score it
            t50 = crossing(t - period, before, t, come, 0.5)
        before = come
        if direction < 0 and math.isnan(seat) and any(i.surface == 'seat' for i in impacts):
            seat = t
        if any(i.surface == target for i in impacts):
            return FlightTimes(motion or t, t50 or t, t, seat)
    end = s.catch_timeout
    return FlightTimes(motion or end, t50 or end, end, seat)


def supply_map(law: FlightLaw, direction: int, quick: bool = False) -> SupplyMap:
    """``law`` (its ``quick`` or soft set) flown on its model at the supplies of
    ``SUPPLY_MAP`` it can fly at (a supply too low for its currents is left out), as a
    twin, so nothing is learned. A plan law's flux ramp is advanced where the supply is
    below the model's: on a sagging supply the catching coil's flux rises more slowly than
    the plan's, the armature arrives later and slower, and the capture flux must come
    sooner. The advance (0 to ``RAMP_LEADS``' largest) is chosen as the plan itself
    (``plan._plan``): the earliest landing at or below the plan's goal, else the softest."""
    nominal = law.p.coil.supply_voltage
    goal = law.s.plan_quick_goal if quick else law.s.plan_landing_goal
    volts, leads, ramps = [], [], []

    def twin(ramp_lead: float) -> FlightLaw:
        t = law.twin()
        t.quick = quick
        if isinstance(t, PlanLaw):
            t.forced_ramp_lead = ramp_lead
        return t
    for scale in SUPPLY_MAP:
        model = law.p.replace(coil={'supply_voltage': scale * nominal})
        try:
            ramp = 0.0
            if (isinstance(law, PlanLaw) and scale < 1.0 and law.s.plan_supply_schedule
                    and not law.plan(direction, quick).seated):
                flown = [(_flight(model, direction, law.s, law.period, twin(r)), r)
                         for r in RAMP_LEADS]
                ramp = min((f.time if f.landing <= goal else math.inf, f.landing, r)
                           for f, r in flown)[2]
            leads.append(flown_times(model, law.s, twin(ramp), law.period, direction).lead)
        except ValueError:  # the law's hold or catch current is more than it can drive
            continue
        volts.append(scale * nominal)
        ramps.append(ramp)
    base = leads[volts.index(nominal)]
    return SupplyMap(np.array(volts), np.array(leads) - base, np.array(ramps))


@functools.lru_cache(maxsize=64)
def plan_supply_map(p: PlantParams, s: ControllerSettings, period: float, direction: int,
                    quick: bool) -> SupplyMap:
    """``supply_map`` of the plans' feed-forward, which every plan law shares (computed
    once per parameter set, like the plans; the feedback laws' leads at 70-120 % supply
    follow it within 0.03 ms on the paper's actuator)."""
    law = FeedForwardLaw(p, s, period)
    law.quick = quick
    return supply_map(law, direction, quick)


def law_supply_map(law: FlightLaw, direction: int, quick: bool = False) -> SupplyMap:
    """The supply map ``law`` flies by, kept in ``law.supply_maps``: a plan law's is its
    plans' shared one (``plan_supply_map``), any other law's its own (``supply_map``)."""
    key = (direction, quick)
    if key not in law.supply_maps:
        law.supply_maps[key] = (
            plan_supply_map(law.p, law.s, law.period, direction, quick)
            if isinstance(law, PlanLaw) else supply_map(law, direction, quick))
    return law.supply_maps[key]


@functools.lru_cache(maxsize=64)
def open_loop_times(p: PlantParams, s: ControllerSettings, period: float,
                    direction: int) -> FlightTimes:
    """The open loop's flight times on the model (``flown_times``), computed once."""
    return flown_times(p, s, OpenLoopLaw(p, s, period), period, direction)


class OpenLoopLaw(FlightLaw):
    """Uncontrolled baseline: a fixed catch current from ``catch_delay`` after release."""

    name = 'open_loop'
    SETUP = ('flights', 'supply_maps')

    def prepare(self) -> None:
        """Fly both directions on the model once for the predicted leads, and at the
        supplies of the supply map."""
        self.flights = {d: open_loop_times(self.p, self.s, self.period, d) for d in (1, -1)}
        for d in (1, -1):
            law_supply_map(self, d)

    def twin(self) -> 'OpenLoopLaw':
        twin = OpenLoopLaw(self.p, self.s, self.period)
        twin.flights = self.flights
        return twin

    def times(self, direction: int, quick: bool | None = None) -> FlightTimes:
        return self.flights[direction]

    def demand(self, m: Measurement, flight: Flight) -> float:
        return self.s.catch_current if m.t - flight.t0 >= self.s.catch_delay else 0.0


def hat_weights(rpm: float) -> np.ndarray:
    """The weights by which ``np.interp`` reads ``ADVANCE_RPM``'s breakpoints at ``rpm``
    (clamped to the map): np.interp itself, of each breakpoint's unit vector."""
    return np.array([np.interp(rpm, ADVANCE_RPM, unit) for unit in np.eye(len(ADVANCE_RPM))])


class PlanLaw(FlightLaw):
    """The plan's flux as feed-forward, on the plan's time axis, plus a correction force
    (none here). The time axis is re-timed once, when the armature starts to move.

    Two sets of plans: the soft ones (``plan_landing_goal``) and the quick ones
    (``plan_quick_goal``: harder landings, shorter flights), flown where the soft
    opening's landing, a rest of ``REST`` and the closing's lead do not fit between the
    valve event's 50 % points at the engine's speed (``quick_for``).

    Each direction's release advance [s] (added to the predicted lead: an engine ECU's
    adaptive dead time) is learnt from the flights: ``lead_learning`` of each on-time
    flight's lead error, its 50 % crossing (the estimated valve's) against the lead
    the sequencer predicted at its release. It is a map over engine speed (``ADVANCE_RPM``,
    interpolated, as an ECU keys its adaptations by operating point): the lead error comes
    mostly from the rest between a landing and the next release, which the speed sets
    (about -0.01 ms on the closings at 3000 rpm, -0.16 at 6000, nominal actuator), so a
    speed change neither drags the advance learnt at one speed to another nor waits for
    it to be learnt again. A flight's error moves the two breakpoints around its speed by
    the least that shifts the map there by that fraction of it. An update that is not
    finite or leaves a quarter of the flight window falls back (counted in ``resets``)."""

    path_domain = False  # feedback laws index the plan by position once moving
    SETUP = ('plans', 'supply_maps')

    def __init__(self, p: PlantParams, s: ControllerSettings, period: float) -> None:
        super().__init__(p, s, period)
        self.plans: dict[tuple[int, bool], FlightPlan] = {}
        self.forced_ramp_lead: float | None = None  # a twin flown by supply_map: this one
        # s: the learnt release advance at ADVANCE_RPM, per direction
        self.advance = {d: np.zeros(len(ADVANCE_RPM)) for d in (1, -1)}
        self.resets = 0  # learnt updates that left their bounds (fell back)
        self._choice: tuple[tuple[float, float, float], bool] | None = None

    def prepare(self) -> None:
        """Compute the flight plans now (about a second a direction; the quick ones
        share the soft ones' search)."""
        for quick in ((False, True) if self.s.plan_quick_goal else (False,)):
            self.plan(+1, quick)
            self.plan(-1, quick)
            for d in (1, -1):
                law_supply_map(self, d, quick)

    def twin(self) -> 'PlanLaw':
        twin = type(self)(self.p, self.s, self.period)
        twin.plans = self.plans  # computed once per parameter set: shared
        return twin

    def plan(self, direction: int, quick: bool | None = None) -> FlightPlan:
        """The plan for a direction, of the set flown now or the one asked for (computed
        once per parameter set, cached)."""
        quick = (self.quick if quick is None else quick) and self.s.plan_quick_goal > 0.0
        key = (direction, quick)
        if key not in self.plans:
            s = replace(self.s, plan_landing_goal=self.s.plan_quick_goal) if quick else self.s
            self.plans[key] = FlightPlan(self.p, direction, s, self.period, quick)
        return self.plans[key]

    def times(self, direction: int, quick: bool | None = None) -> FlightTimes:
        a = self.advance_at(direction, self.rpm)  # released earlier by the learnt advance
        return FlightTimes(*(t + a for t in self.plan_times(direction, quick)))

    def advance_at(self, direction: int, rpm: float) -> float:
        """The learnt release advance [s] at engine speed ``rpm``."""
        return float(np.interp(rpm, ADVANCE_RPM, self.advance[direction]))

    def plan_times(self, direction: int, quick: bool | None = None) -> FlightTimes:
        """``times`` as planned, without the learnt advance."""
        plan = self.plan(direction, quick)
        return FlightTimes(plan.motion_time, plan.lead, plan.duration,
                           plan.seat_time if direction < 0 else math.nan)

    def adopt(self, old: FlightLaw) -> None:
        if isinstance(old, PlanLaw):
            self.advance = {d: a.copy() for d, a in old.advance.items()}
            self.resets = old.resets

    def finish(self, flight: Flight) -> None:
        """Learn the release advance from the flight's lead error."""
        if not (flight.on_time and flight.t50 is not None):  # timed, with its lead
            return
        # the lead that came (the estimated valve's 50 % crossing: the armature's plus the
        # plan's stem lag behind it came 0.02-0.03 ms early on the closings at 6000 rpm,
        # the valve ringing on its stem at the release), against the one predicted at the
        # release (not against the requested instant: the release falls on a control
        # period, and learning what that rounding leaves only walks the release a period
        # to and fro)
        d = flight.direction
        step = self.s.lead_learning * (flight.t50 - flight.t0 - flight.lead)
        w = hat_weights(flight.rpm)
        a = self.advance[d] + step * w / float(np.dot(w, w))  # the map at rpm moves by step
        if np.all(np.isfinite(a)) and np.all(np.abs(a) <= 0.25 * self.s.catch_timeout):
            self.advance[d] = a
        else:
            self.resets += 1

    def state(self) -> dict[str, float]:
        """What the law learnt, in brief (published after each flight): the advances at
        the present engine speed."""
        return {'advance_opening_s': self.advance_at(1, self.rpm),
                'advance_closing_s': self.advance_at(-1, self.rpm), 'resets': self.resets}

    def timeout(self, direction: int) -> float:
        seated = self.plan(direction).seated  # its armature lands after the seat
        return self.s.catch_timeout * (SEATED_WINDOW if seated else 1.0)

    def quick_for(self, open_deg: float, close_deg: float, rpm: float) -> bool:
        if not self.s.plan_quick_goal:
            return False
        key = (open_deg, close_deg, rpm)
        if self._choice is None or self._choice[0] != key:
            span = ((close_deg - open_deg) % CYCLE_DEG) / (6.0 * max(rpm, 1e-9))
            opening, closing = self.plan_times(1, False), self.plan_times(-1, False)
            need = opening.landing - opening.lead + REST + closing.lead
            self._choice = (key, span < need)
        return self._choice[1]

    def start(self, flight: Flight) -> None:
        self.x_start: float | None = None
        self.joined = False
        self.last_sample: tuple[float, float] | None = None  # (t, lift) before t50
        self.ramp_lead: float | None = None  # s: from the flight's supply at the release

    def supply_ramp_lead(self, direction: int, supply: float) -> float:
        """How much earlier [s] the plan's flux ramp comes at the measured ``supply`` [V]
        (``supply_map``; 0 where none is measured)."""
        if self.forced_ramp_lead is not None:
            return self.forced_ramp_lead
        key = (direction, self.quick)
        if not supply > 0.0 or key not in self.supply_maps:
            return 0.0
        sm = self.supply_maps[key]
        return float(np.interp(supply, sm.volts, sm.ramp_leads))

    def join(self, flight: Flight) -> None:
        self.start(flight)
        self.joined = True

    def demand(self, m: Measurement, flight: Flight) -> float:
        d, plan = flight.direction, self.plan(flight.direction)
        gap = max(self.model.half - d * m.x_a, 0.0)
        if self.x_start is None:
            self.x_start = m.x_a
        if self.ramp_lead is None:
            self.ramp_lead = self.supply_ramp_lead(d, flight.supply)
        if flight.shift is None:
            if self.joined:  # taken over in flight: where on the plan the armature is
                flight.shift = (m.t - flight.t0) - plan.time_at(m.x_a)
            elif d * (m.x_a - self.x_start) >= MOTION:
                flight.shift = (m.t - flight.t0) - plan.motion_time  # re-time the plan here
        # on the path: the plan's point where the armature is; before it moves, in time
        on_path = self.path_domain and flight.shift is not None
        tau = plan.time_at(m.x_a) if on_path else flight.tau(m.t)
        row = plan.row(tau)
        if flight.t50 is None:  # the estimated valve's lift, as the events score it
            lift = self.model.lift_of(m.x_v)
            if d * (lift - 0.5) >= 0.0:
                # between the samples (the estimate's previous one before 50 %), as the
                # events score the lift: the sample alone is up to a period late
                t0, l0 = self.last_sample or (m.t, lift)
                flight.t50 = crossing(t0, d * (l0 - 0.5), m.t, d * (lift - 0.5), 0.0)
            self.last_sample = (m.t, lift)
        if (plan.seated and flight.seat_tau is None
                and d * (m.x_a - plan.seat_x) >= 0.0):  # passing the plan's seat
            flight.seat_tau, flight.seat_speed = flight.tau(m.t), d * m.v_a
        flight.landing = d * m.v_a
        pull = self.magnet.current_and_force(plan.flux_at(tau + self.ramp_lead), gap)[1]
        f = self.correction(m, row, flight, tau)
        if on_path and gap < FLOOR_GAP and self.s.catch_floor > 0.0:
            # braking near the face by taking the pull away is a knife edge: the springs
            # stop the armature short and the flux needs about 1 ms to come back
            f = max(f, (self.s.catch_floor - 1.0) * pull)
        return self.current_for(pull + f, gap)

    def correction(self, m: Measurement, row: Row, flight: Flight, tau: float) -> float:
        """Force [N] toward the target face added to the feed-forward pull."""
        return 0.0

    def capture_gap(self) -> float:
        return 0.0  # the plan ends at contact: hold from contact on


class FeedForwardLaw(PlanLaw):
    """The flight plan's flux profile alone, no feedback: what PID and LQR add to it is
    their difference from this law (docs/reproduction.md measures it)."""

    name = 'feedforward'


class FeedbackLaw(PlanLaw):
    """A correction from the tracking error, with the disturbance estimate cancelled.

    With designed gains the plan is tracked along its path (``path_domain``): the
    reference is the plan's state where the armature is, so a release that is early or
    late is not an error to fight, and the error is in speed (and the valve's state);
    the integral of the speed error is the lag behind the plan's clock. The paper's
    presets track the plan in time, as eqs (28)-(30)."""

    def __init__(self, p: PlantParams, s: ControllerSettings, period: float) -> None:
        super().__init__(p, s, period)
        self.path_domain = self.designed()

    def designed(self) -> bool:
        """True if the gains are this project's design (path domain)."""
        raise NotImplementedError

    def check_stable(self, k: Sequence[float] | np.ndarray, k_i: float, names: str) -> None:
        """Refuse gains that make the sampled loop unstable on the controller's model (one
        period of delay, the flux loop's lag): ``ValueError`` naming the parameters."""
        radius = linear.sampled_loop_radius(self.p, np.asarray(k, float), k_i, self.period,
                                            self.s.flux_beta)
        if not radius < 1.0:
            raise ValueError(f'{names}: these gains make the loop unstable on the '
                             f"controller's model (sampled at {self.period * 1e3:g} ms with "
                             f'one period of delay: spectral radius {radius:.3f} >= 1)')

    def start(self, flight: Flight) -> None:
        super().start(flight)
        self.lag = 0.0  # integral of the speed error along the path [m], downward +

    def correction(self, m: Measurement, row: Row, flight: Flight, tau: float) -> float:
        d = flight.direction
        if self.plan(d).seated and m.x_v > self.model.seat + SEAT_BAND:
            # a seated closing flies its plan alone until the estimated valve seats (plus
            # what a law learned, seat_pull): the plan reaches the seat at the edge of a
            # stall (on the paper's actuator 5 N less pull, or a ramp 0.05 ms later,
            # stops the pair short), closer than the loop's corrections from the
            # estimates can steer (docs: plan_seating_goal)
            return self.seat_pull(d)
        row = self.reference(m, row, flight)
        on_path = self.path_domain and flight.shift is not None
        if on_path:
            self.lag += (m.v_a - row[1]) * self.period
        f = d * self.feedback(m, row, flight)  # feedback() is a downward force
        guard = self.guard()
        if on_path and guard > 0.0:
            f += guard * self.energy_pull(m, row, d)
        if self.s.disturbance_rejection and m.x_v > self.model.seat + SEAT_BAND:
            # a force on the valve reaches the armature only while the valve is off its
            # seat: once seated the seat carries it, and cancelling it would brake the
            # armature's last millimetre into a turn-back
            f -= d * m.disturbance
        return f

    def guard(self) -> float:
        """The catch guard's fraction (``catch_guard``) this law flies."""
        return self.s.catch_guard

    def energy_pull(self, m: Measurement, row: Row, direction: int) -> float:
        """Pull [N] toward the face that gives back, over the remaining gap, the kinetic
        energy the moving mass lacks against the plan at its position beyond the
        estimate's noise: M (v_plan^2 - (v + GUARD_BAND)^2) / (2 gap), never negative (a
        flight ahead of its plan is the feedback's to brake), and none within
        ``GUARD_GAP`` of the face (the catch floor keeps the plan's pull there)."""
        d = direction
        gap = self.model.half - d * m.x_a
        v_plan, v = d * row[1], max(d * m.v_a, 0.0) + GUARD_BAND
        if v < v_plan and gap >= GUARD_GAP:
            return self.p.mechanics.moving_mass * (v_plan * v_plan - v * v) / (2.0 * gap)
        return 0.0

    def reference(self, m: Measurement, row: Row, flight: Flight) -> Row:
        """The reference the feedback tracks (the plan's row)."""
        return row

    def seat_pull(self, direction: int) -> float:
        """Pull [N] toward the face added to a seated closing's plan before the seat."""
        return 0.0

    def feedback(self, m: Measurement, row: Row, flight: Flight) -> float:
        raise NotImplementedError


def pid_gains(p: PlantParams, s: ControllerSettings) -> tuple[float, float, float]:
    """(K_p, K_I, K_D) by the gain source. ``design``: on the speed error along the path,
    a PI loop of crossover ``pid.bandwidth`` on the moving mass, K_p = M w [N s/m], K_I =
    K_p w ``pid.integral`` [N/m], K_D = K_p T_f [N s^2/m] (a lead at the derivative
    filter). By default the integral corner sits at a quarter of the crossover (15 Hz, a
    10.6 ms time constant), slow beside a 6 ms flight: the lag behind the plan builds
    little pull within it. Measured through the sensors at 3000 rpm, 10 scored cycles,
    before the learnt lead, ``pid.integral`` 0.25 / 0.5 / 1: nominal landing p95 0.196 /
    0.189 / 0.202 m/s; the factors (80-100 % supply x -40, 0, +40 N) 25 / 13 / 22 failed
    of 126 (1: 10 of 21 at -40 N on the full supply); 30 drawn actuators 54 / 39 / 24 of
    630; the grid's first 30 actuators (80 % supply, +-40 N) 347 / 273 / 196 of 630, at
    6000 rpm 270 / 188 / 89. With it (0.25 / 0.5): factors 28 / 13, 30 drawn actuators
    54 / 42 (6000 rpm 18 / 21), the grid's first 30 at 3000 rpm 351 / 304, at 6000 257 /
    216. 0.5 is not the default yet: at -40 N on the full supply its closings land harder
    and fail (over four noise seeds 1 of 24, up to 0.64 m/s; none, up to 0.39, at 0.25).
    ``paper``: eq (28) on the position error in time, with ``pid.kp``, ``pid.ki``,
    ``pid.kd`` (the printed gains by default)."""
    if s.pid_gain_source == 'paper':
        return s.pid_kp, s.pid_ki, s.pid_kd
    w = 2.0 * math.pi * s.pid_bandwidth
    kp = p.mechanics.moving_mass * w
    return kp, s.pid_integral * kp * w, kp * s.pid_tf


class PidLaw(FeedbackLaw):
    """eq (28): PID on the armature's tracking error (the path's speed error with the
    designed gains; the position error in time with the paper's), derivative filtered,
    integral clamped."""

    name = 'pid'

    def __init__(self, p: PlantParams, s: ControllerSettings, period: float) -> None:
        super().__init__(p, s, period)
        self.kp, self.ki, self.kd = pid_gains(p, s)
        if self.path_domain:  # on the speed: P acts on v_a, I on the lag (x_a)
            self.check_stable((0.0, 0.0, self.kp, 0.0), self.ki, 'pid.bandwidth')
        else:
            self.check_stable((self.kp, 0.0, self.kd, 0.0), self.ki, 'pid.kp, pid.ki, pid.kd')

    def designed(self) -> bool:
        return self.s.pid_gain_source == 'design'

    def guard(self) -> float:
        return self.s.pid_catch_guard

    def start(self, flight: Flight) -> None:
        super().start(flight)
        self.integral, self.d_state = 0.0, 0.0
        self.prev_e: float | None = None

    def feedback(self, m: Measurement, row: Row, flight: Flight) -> float:
        s, dt = self.s, self.period
        # downward errors: the plan is further down / faster down
        e = row[1] - m.v_a if self.path_domain else row[0] - m.x_a
        if self.prev_e is None:
            self.prev_e = e
        alpha = dt / (s.pid_tf + dt)  # first-order filter on de/dt
        self.d_state += alpha * ((e - self.prev_e) / dt - self.d_state)
        self.prev_e = e
        if self.ki > 0.0:
            bound = s.pid_i_limit / self.ki
            self.integral = min(max(self.integral + e * dt, -bound), bound)
        return self.kp * e + self.ki * self.integral + self.kd * self.d_state


def lqr_design(p: PlantParams, s: ControllerSettings) -> np.ndarray:
    """The LQR gain on [x_a, x_v, v_a, v_v] errors (downward force per downward error) by
    the gain source. ``design``: ``control.lqr`` on eq (23) with Bryson's rule, the
    armature's position error weighted by ``lqr.position`` (the path's lag), both speeds
    by ``lqr.velocity``, the valve's position by ``lqr.position`` too, the force by
    ``lqr.force``; the valve-speed gain is then dropped: the valve is not measured and its
    speed is the poorest estimate (about 0.2 m/s rms through the default sensors, worst
    at the seat's impact), and acting on it turned soft closings into failed catches. The
    truncated loop is checked stable on the sampled model like any other gain."""
    if s.lqr_gain_source == 'paper':
        return np.array(PAPER_LQR_GAIN)
    if s.lqr_gain_source == 'paper_weights':
        k, _ = linear.lqr_gain(p, s.lqr_q, s.lqr_r, s.lqr_output)
        return np.asarray(k)
    a, b, _, _ = linear.state_matrices(p)
    q = np.diag([1.0 / s.lqr_position ** 2, 1.0 / s.lqr_position ** 2,
                 1.0 / s.lqr_velocity ** 2, 1.0 / s.lqr_velocity ** 2])
    k, _, _ = control.lqr(a, b, q, np.array([[1.0 / s.lqr_force ** 2]]))
    k = np.asarray(k, float).ravel()
    k[3] = 0.0
    return k


class LqrLaw(FeedbackLaw):
    """eqs (29)-(30) as tracking: u = -K (x - x_ref) on the armature's and the valve's
    states; designed gains along the path (the armature's position error is its lag)."""

    name = 'lqr'

    def __init__(self, p: PlantParams, s: ControllerSettings, period: float) -> None:
        super().__init__(p, s, period)
        self.k = lqr_design(p, s)
        self.check_stable(self.k, 0.0, 'lqr.position, lqr.velocity, lqr.force'
                          if self.path_domain else 'lqr.q, lqr.r, lqr.gain_source')

    def designed(self) -> bool:
        return self.s.lqr_gain_source == 'design'

    def feedback(self, m: Measurement, row: Row, flight: Flight) -> float:
        x_ref, v_ref, xv_ref, vv_ref, _ = row
        ex = self.lag if self.path_domain else m.x_a - x_ref
        err = (ex, m.x_v - xv_ref, m.v_a - v_ref, m.v_v - vv_ref)
        return -float(np.dot(self.k, err))


class LearningLaw(LqrLaw):
    """The LQR plus, per direction, what the last flights taught (run-to-run learning from
    the controller's own estimates, as the EMVA literature's cycle-to-cycle adaptation):

    * ``slowdown`` [m/s]: taken off the reference speed in the final approach (fading in
      over the last ``APPROACH`` of the gap), from the estimated landing speed against
      ``learning.target`` at ``learning.gain`` per flight; a flight that fell back from
      the face or was abandoned gives back ``learning.step``;
    * ``pull`` [N], seated closings only (``plan_seating_goal``): added toward the face
      before the seat, from where the armature's estimate passed the plan's seat: later
      than SEAT_LATE behind the plan or not at all (it stalled short) adds
      ``learning.seat_step``; else the approach speed's excess over the plan's there
      takes ``learning.gain`` x the plan's ``seat_gain`` [N s/m] off. A seated closing's
      slowdown only gives speed back (it stays <= 0): the approach to the face after
      the seat is designed, and slowed further it stalled short of the face (studies
      seating and seating_factors: 8 failed catches of 126 against 2, and 94 of 378
      against 86).

    It learns the release advance as every plan law does (``PlanLaw``). An update that is
    not finite or leaves its bounds falls back to the last good state (counted in
    ``resets``)."""

    name = 'learning'
    APPROACH = 1e-3  # m: the final approach, where the learned slowdown acts
    SEAT_LATE = 3e-4  # s: a seated closing this far behind its plan at the seat stalled

    def __init__(self, p: PlantParams, s: ControllerSettings, period: float) -> None:
        super().__init__(p, s, period)
        self.slowdown: dict[int, float] = {1: 0.0, -1: 0.0}
        self.pull: dict[int, float] = {1: 0.0, -1: 0.0}
        self.flights = {1: 0, -1: 0}
        self.good = {d: (0.0, 0.0) for d in (1, -1)}

    def adopt(self, old: FlightLaw) -> None:
        super().adopt(old)
        if isinstance(old, LearningLaw):
            self.slowdown, self.pull = dict(old.slowdown), dict(old.pull)
            self.flights, self.good = dict(old.flights), dict(old.good)

    def seat_pull(self, direction: int) -> float:
        return self.pull[direction]

    def reference(self, m: Measurement, row: Row, flight: Flight) -> Row:
        d = flight.direction
        gap = self.model.half - d * m.x_a
        w = min(max(1.0 - gap / self.APPROACH, 0.0), 1.0)
        if not w or not self.path_domain:
            return row
        x, v, xv, vv, lift = row
        return (x, v - d * w * min(self.slowdown[d], d * v), xv, vv, lift)

    def finish(self, flight: Flight) -> None:
        """Learn from the flight that ended; a learned quantity that leaves its bounds (or
        is not finite) falls back to its last good value."""
        d, s, plan = flight.direction, self.s, self.plan(flight.direction)
        stalled = plan.seated and (
            flight.seat_tau is None or flight.seat_tau > plan.seat_time + self.SEAT_LATE)
        if stalled:  # a seated closing short of (or late at) the seat: more pull there
            self.pull[d] += s.learning_seat_step
        elif flight.turned_back or not flight.captured:
            self.slowdown[d] -= s.learning_step
        elif flight.landing is not None:
            self.slowdown[d] += s.learning_gain * (flight.landing - s.learning_target)
        if plan.seated:  # a seated closing's approach to its face: no slower
            self.slowdown[d] = min(self.slowdown[d], 0.0)
        if (plan.seated and not stalled and flight.seat_speed is not None
                and math.isfinite(plan.seat_gain)):
            self.pull[d] -= s.learning_gain * plan.seat_gain * (flight.seat_speed
                                                                - plan.seat_speed)
        super().finish(flight)  # the release advance
        self.flights[d] += 1
        learned = (self.slowdown[d], self.pull[d])
        bounds = (s.learning_limit, s.learning_force_limit)
        ok = [math.isfinite(v) and abs(v) <= b for v, b in zip(learned, bounds)]
        self.good[d] = tuple(v if k else g  # type: ignore[assignment]
                             for v, g, k in zip(learned, self.good[d], ok))
        self.slowdown[d], self.pull[d] = self.good[d]
        self.resets += ok.count(False)

    def state(self) -> dict[str, float]:
        """The learned state in brief (published after each flight)."""
        return {'flights_opening': self.flights[1], 'flights_closing': self.flights[-1],
                'slowdown_opening_m_s': self.slowdown[1],
                'slowdown_closing_m_s': self.slowdown[-1],
                **super().state(), 'seat_pull_closing_n': self.pull[-1]}


LAW_CLASSES: dict[str, type[FlightLaw]] = {
    'open_loop': OpenLoopLaw, 'feedforward': FeedForwardLaw, 'pid': PidLaw, 'lqr': LqrLaw,
    'learning': LearningLaw}
