"""A flight's plan on the controller's model: the catch-coil flux feed-forward and the
trajectory the feedback laws track.

The catching coil holds a constant flux ``flux`` from the release command until
``ramp_time``, then is driven (at the supply's slew rate) to the soft-capture flux, whose
pull is ``capture_margin`` times the spring load at the target face; holding begins at
contact. Constant flux, not current: at constant flux the unsaturated pull
(F = lambda^2 / 4 K_ka) does not grow as 1/g^2, so there is no run-in; and the ramp makes
the pull follow the rising spring load into the face.

(flux, ramp_time) are searched on the model (``Plant`` with the sequencer: release drag,
stem compliance, lash, damping are the model's): the earliest landing at or below
``plan_landing_goal``, else the softest, within ``plan_max_time``, of the profiles that do
not stall (``stalls``: slower than 0.05 m/s within 1 mm of the face; one that does is
taken only where none other lands). The softer the goal, the longer the final approach:
on the paper's actuator the opening plan lands at 0.147 m/s 8.3 ms after its release with
the default 0.05 m/s goal (the softest, 0.078 m/s after 8.7 ms, stops its model armature
0.17 mm out), at 0.207 m/s after 7.6 ms with the paper's 0.23 m/s (docs/robustness.md,
``landing_goal``). The model's trajectory under the chosen profile (armature and valve,
position and velocity, lift) is the reference.

A closing can be planned for the valve's seat as well (``plan_seating_goal`` > 0): with
Table 2's soft stem the valve meets its seat while the armature is still about 0.9 mm from
its face, so a catch flux that pulls the pair in fast enough to land the armature seats
the valve at the speed of the whole flight (1.7 m/s). A seated plan holds the catching
coil at zero flux until ``ramp_time``, then ramps it at ``slope`` [Wb/s] so that the pair
reaches the seat slowly with the pull already built (a late ramp: the earliest model
seating at or below the goal); from the seat on the armature is flown on the model along
a speed reference into its face (``creep_pull``). The flux demanded at each period is
the plan's feed-forward. Such a plan reaches the seat at the edge of a stall (5 N less
pull on the paper's actuator stops the pair short, 5 N more seats it at 0.27 instead of
0.15 m/s), so the feedback laws fly it alone until the seat (``laws.FeedbackLaw``), and
``seat_gain`` gives the learning law its step for a pull the model lacks.
"""
from __future__ import annotations

import functools
import math
from dataclasses import replace
from typing import TYPE_CHECKING, NamedTuple, Sequence

import numpy as np

from emva_ros.core.events import TURN_BACK, crossing
from emva_ros.core.flight import ControllerSettings, FlightLaw, ValveGeometry, measure
from emva_ros.core.magnet import make_magnet
from emva_ros.core.params import PlantParams
from emva_ros.core.plant import Plant
from emva_ros.core.reference import FlightTimes

if TYPE_CHECKING:
    from emva_ros.core.controller import ValveController
    from emva_ros.core.flight import Flight, Measurement

MOTION = 2e-4  # m: an armature this far from its starting face is moving (re-timing)
Row = tuple[float, float, float, float, float]  # x_a, v_a, x_v, v_v, lift fraction
# A seated closing after its seat: the armature's speed reference into its face is
# min(CREEP_SPEED, sqrt(v_land^2 + 2 CREEP_BRAKING gap)), tracked on the model with a speed
# loop of CREEP_GAIN [1/s]. v_land is plan_landing_goal, at least CREEP_LANDING: a slower
# final approach stalls the armature short of its face through the sensors (nominal
# actuator, 3000 rpm, 10 scored cycles: with 0.05 m/s LQR failed 2 catches of 20 and PID
# 1 of 20 at 1500 rpm with 0.1; none of 20 for either with 0.15). On the paper's actuator the
# armature lands 3-3.5 ms after the seat (the catch flux rising toward saturation sets the
# pace): so a seated closing may take SEATED_WINDOW times the flight window (the valve's
# timing ends at the seat; the armature then has the valve's closed time to land).
CREEP_SPEED, CREEP_BRAKING, CREEP_GAIN, CREEP_LANDING = 1.0, 400.0, 6000.0, 0.15
SEATED_WINDOW = 1.5
ARRIVAL_BAND = 5e-6  # m: a model valve stopped this close to its seat has arrived (a bounce)
# A profile whose model armature slows below STALL_SPEED (or below its landing speed, if
# slower) within STALL_REACH of its face stalls there: the search takes one only where no
# other lands. On the paper's actuator the softest opening (0.078 m/s, 8.7 ms) stops its
# model armature 0.17 mm out (-0.004 m/s at its slowest) and creeps in; a law tracking
# that path follows it into the stall, and an actuator a little weaker than the model
# turns back there (the robustness grid, 3000 rpm: PID's openings turned back 0.29-0.47
# mm short). Measured offline on the grid's points, the old plan -> this rule: failed
# catches within the envelope PID 43 -> 19 of 2020 (pid.catch_guard 1), LQR 20 -> 15,
# learning 38 -> 29, the plan alone 75 -> 67; 30 drawn actuators PID 28 -> 27, LQR 16 ->
# 11. Its cost: nominal landing p95 (6 noise seeds x 10 cycles) PID 0.175 -> 0.205 m/s,
# LQR 0.207 -> 0.231, learning 0.265 -> 0.287; the quick plans (6000 rpm) unchanged
STALL_SPEED, STALL_REACH = 0.05, 1e-3  # m/s, m
RAMP_SLOPES = (8.0, 12.0, 16.0, 22.0)  # Wb/s: the seated closings' catch-flux ramps (the
#                                        supply's 24 V slews at most 24 Wb/s at zero current)


class FlightPlan:
    """The plan of one direction: flux feed-forward and reference trajectory."""

    def __init__(self, p: PlantParams, direction: int, s: ControllerSettings,
                 period: float, quick: bool = False) -> None:
        self.direction, self.period = direction, period
        ps = plan_settings(s, quick)
        seated = _seated(p, ps, period) if direction < 0 and ps.plan_seating_goal else None
        self.fluxes: tuple[float, ...] | None = None  # a seated plan's flux per period
        self.seating_speed: float | None = None  # the model's valve at its seat [m/s]
        self.seat_gain = math.inf  # a seated plan's pull per approach speed [N s/m]
        if seated is None:  # the armature's landing alone (or no seated plan catches)
            (self.flux, self.ramp_time, self.soft_flux, self.landing_speed,
             self.table) = _plan(p, direction, ps, period, quick)
        else:
            (self.ramp_time, self.slope, self.seating_speed, self.landing_speed,
             self.table, self.fluxes, self.seat_gain) = seated
            self.flux, self.soft_flux = 0.0, max(self.fluxes)  # (before the ramp; peak)
        self.duration = len(self.table) * period
        # the model's valve on its seat (a closing; the landing if it never seats first)
        k_seat = seat_row(self.table) if direction < 0 else len(self.table) - 1
        self.seat_time = period * k_seat
        # the armature there: position [m] and approach speed [m/s] (the learning law's
        # measure of a seated closing's approach)
        self.seat_x, self.seat_speed = self.table[k_seat][0], direction * self.table[k_seat][1]
        lift = [row[4] for row in self.table]
        fractions = lift if direction > 0 else [1.0 - x for x in lift]
        # release command to 50 % lift on the model [s], between the periods' samples as
        # the events score it (the first sample past 50 % is up to a period late)
        self.lead = crossing_time(fractions, 0.5, period)
        # how far toward the target the plan has come by each step (never back)
        self._reach = np.maximum.accumulate([direction * row[0] for row in self.table])
        self._reach = self._reach + np.arange(len(self._reach)) * 1e-12  # strictly rising
        self._steps = np.arange(len(self._reach), dtype=float)
        start = self.table[0][0]
        self.motion_time = period * next(
            (k for k, row in enumerate(self.table)
             if direction * (row[0] - start) >= MOTION), len(self.table) - 1)

    @property
    def seated(self) -> bool:
        """A closing planned for the valve's seat too (``plan_seating_goal``)."""
        return self.fluxes is not None

    def flux_at(self, tau: float) -> float:
        """Planned catch-coil flux [Wb] ``tau`` seconds into the plan."""
        if self.fluxes is not None:  # as the model was flown: held over each period
            return self.fluxes[min(max(int(tau / self.period + 1e-9), 0),
                                   len(self.fluxes) - 1)]
        return profile_flux(tau, self.flux, self.ramp_time, self.soft_flux)

    def row(self, tau: float) -> Row:
        """The planned (x_a, v_a, x_v, v_v, lift fraction) ``tau`` seconds in
        (interpolated between periods)."""
        u = min(max(tau / self.period, 0.0), len(self.table) - 1.0)
        k = min(int(u), len(self.table) - 2)
        w = u - k
        a, b = self.table[k], self.table[k + 1]
        return tuple(x + w * (y - x) for x, y in zip(a, b))  # type: ignore[return-value]

    def time_at(self, x_a: float) -> float:
        """Time into the plan [s] at which the planned armature first reaches ``x_a``
        (interpolated; the plan's path as a function of position)."""
        k = float(np.interp(self.direction * x_a, self._reach, self._steps))
        return k * self.period

    def at(self, tau: float) -> tuple[float, float]:
        """Planned armature (x [m], v [m/s]) ``tau`` seconds into the plan."""
        row = self.row(tau)
        return row[0], row[1]


def seat_row(path: Sequence[Row]) -> int:
    """Index of the first row whose valve is on its seat (lift <= 0), else the last."""
    return next((k for k, row in enumerate(path) if row[4] <= 0.0), len(path) - 1)


def crossing_time(fractions: Sequence[float], level: float, period: float) -> float:
    """When [s] samples ``fractions`` (one per ``period`` from 0) first reach ``level``,
    linear between the samples around it (``events.crossing``; the last sample's time if
    they never do)."""
    k = next((k for k, f in enumerate(fractions) if f >= level), len(fractions) - 1)
    if k == 0 or fractions[k] < level:
        return k * period
    return crossing((k - 1) * period, fractions[k - 1], k * period, fractions[k], level)


def profile_flux(tau: float, flux: float, ramp_time: float, soft_flux: float) -> float:
    """The plan's catch-coil flux reference [Wb] ``tau`` s after the command (the flux
    loop then slews to it as fast as the supply allows)."""
    return flux if tau < ramp_time else soft_flux


def soft_capture_flux(p: PlantParams, s: ControllerSettings, direction: int) -> float:
    """Flux [Wb] whose pull at contact is capture_margin times the face's spring load."""
    mag, geo = make_magnet(p.magnet), ValveGeometry(p)
    m = p.mechanics
    load = (m.preload_force + m.k_u * geo.half if direction < 0 else
            (m.k_l * geo.r + m.k_u) * geo.half)
    current = mag.current_for_force(s.capture_margin * load, 0.0)
    return mag.flux(current, 0.0)


def plan_settings(s: ControllerSettings, quick: bool = False) -> ControllerSettings:
    """Only what the plan depends on (so a gain change does not re-plan; the quick
    search's probe only for a quick plan)."""
    probe = s.plan_quick_probe if quick else ControllerSettings().plan_quick_probe
    return ControllerSettings(hold_current=s.hold_current, flux_beta=s.flux_beta,
                              capture_margin=s.capture_margin, plan_max_time=s.plan_max_time,
                              plan_landing_goal=s.plan_landing_goal,
                              plan_seating_goal=s.plan_seating_goal,
                              plan_quick_probe=probe,
                              catch_timeout=s.catch_timeout)


class _ModelFlight(FlightLaw):
    """A law flown on the model to find a plan: on its own clock, held from contact on."""

    def capture_gap(self) -> float:
        return 0.0  # hold from contact on

    def times(self, direction: int, quick: bool | None = None) -> FlightTimes:
        return FlightTimes(0.0, 0.0, 0.0)  # flown on its own clock: nothing to advance


class _ProfileFlight(_ModelFlight):
    """A catching coil following a fixed flux profile (how a plan is flown on the model)."""

    name = '_profile'

    def __init__(self, p: PlantParams, s: ControllerSettings, period: float, flux: float,
                 ramp_time: float, soft_flux: float) -> None:
        super().__init__(p, s, period)
        self.flux, self.ramp_time, self.soft_flux = flux, ramp_time, soft_flux

    def demand(self, m: Measurement, flight: Flight) -> float:
        lam = profile_flux(flight.tau(m.t), self.flux, self.ramp_time, self.soft_flux)
        return self.flux_current(lam, self.model.half - flight.direction * m.x_a)


def model_flight(p: PlantParams, s: ControllerSettings, law: FlightLaw, period: float,
                 direction: int) -> tuple[Plant, 'ValveController']:
    """The model held at the start face of a ``direction`` flight with the hold current,
    and the sequencer flying ``law`` from there (how a plan or a lead is found)."""
    from emva_ros.core.controller import ValveController  # the sequencer flies the law
    start = 'closed' if direction > 0 else 'open'
    plant = Plant(p, period)
    plant.reset(start, current_upper=s.hold_current if direction > 0 else 0.0,
                current_lower=s.hold_current if direction < 0 else 0.0)
    return plant, ValveController(p, s, law, period, phase=start)


class Flown(NamedTuple):
    """A flight on the model: the armature's landing speed [m/s] and time [s] after the
    release command (inf: none within plan_max_time), its trajectory, and (closings
    flown for the seat) the valve's first seat contact speed and time (inf: none)."""

    landing: float
    time: float
    path: list[Row]
    seating: float = math.inf
    seat_time: float = math.inf


def _flight(p: PlantParams, direction: int, settings: ControllerSettings, period: float,
            law: FlightLaw, seated: bool = False, pull: float = 0.0) -> Flown:
    """Fly ``law`` on the model from the start face (with ``pull`` [N] more toward the
    target face on the armature than the model has). With ``seated`` the valve's seat is
    recorded, and the flight ends unlanded where the armature turns back (``TURN_BACK``
    short of its closest approach, as the events count a failed catch) or where the law
    says it is done (``_SeatedFlight.done``)."""
    target = 'lower_pole' if direction > 0 else 'upper_pole'
    geo = ValveGeometry(p)
    plant, ctl = model_flight(p, settings, law, period, direction)
    plant.set_armature_force(direction * pull)
    path: list[Row] = []
    seat, least = (math.inf, math.inf), math.inf
    for k in range(int(round(settings.plan_max_time / period))):
        y = plant.y
        path.append((y[0], y[2], y[1], y[3], geo.lift_of(y[1])))
        impacts = plant.step(*ctl.step(measure(plant), direction > 0))
        if seated:
            seat = next(((i.speed, (k + 1) * period) for i in impacts
                         if i.surface == 'seat' and seat[1] == math.inf), seat)
            gap = geo.half - direction * plant.y[0]
            least = min(least, gap)
            if gap > least + TURN_BACK or (isinstance(law, _SeatedFlight) and law.done):
                return Flown(math.inf, math.inf, path, *seat)
        hits = [i for i in impacts if i.surface == target]
        if hits:
            y = plant.y
            path.append((direction * geo.half, 0.0, y[1], y[3], geo.lift_of(y[1])))
            return Flown(hits[0].speed, (k + 1) * period, path, *seat)
    return Flown(math.inf, math.inf, path, *seat)


def _fly(p: PlantParams, direction: int, settings: ControllerSettings, period: float,
         flux: float, ramp: float, soft: float, pull: float = 0.0
         ) -> tuple[float, float, list[Row]]:
    """(landing speed, landing time, trajectory) of the profile (flux, ramp, then the
    soft-capture flux ``soft``) on the model, with ``pull`` [N] more toward the target
    face on the armature (inf, inf if it does not land within plan_max_time)."""
    law = _ProfileFlight(p, settings, period, flux, ramp, soft)
    return _flight(p, direction, settings, period, law, False, pull)[:3]


def stalls(p: PlantParams, direction: int, path: Sequence[Row], landing: float) -> bool:
    """Whether the model armature's speed toward its face falls below STALL_SPEED (or
    its ``landing`` speed [m/s], if slower) within STALL_REACH of the face, before it."""
    half, floor = ValveGeometry(p).half, min(STALL_SPEED, landing)
    return any(0.0 < half - direction * x < STALL_REACH and direction * v < floor
               for x, v, *_ in path)


def _profile(p: PlantParams, direction: int, settings: ControllerSettings, period: float,
             flux: float, ramp: float, soft: float) -> tuple[float, float, bool]:
    """(landing speed, landing time, whether it stalls) of a profile on the model."""
    speed, t, path = _fly(p, direction, settings, period, flux, ramp, soft)
    return speed, t, math.isfinite(speed) and stalls(p, direction, path, speed)


class _SeatedFlight(_ModelFlight):
    """A closing flown for the seat on the model (how a seated plan is found): zero catch
    flux until ``ramp_time``, then a ramp at ``slope`` [Wb/s] until the valve seats; from
    there the armature along the creep reference into its face (``creep_pull``). Records
    the flux it demands each period (the plan's feed-forward). With ``to_seat`` the
    flight is ``done`` at the seat (the search's first pass)."""

    name = '_seated'

    def __init__(self, p: PlantParams, s: ControllerSettings, period: float,
                 ramp_time: float, slope: float, to_seat: bool = False) -> None:
        super().__init__(p, s, period)
        self.ramp_time, self.slope, self.to_seat = ramp_time, slope, to_seat
        self.seated = self.done = False
        self.fluxes: list[float] = []

    def demand(self, m: Measurement, flight: Flight) -> float:
        gap = self.model.half + m.x_a  # a closing: the upper face
        # arrived: on the seat, or stopped (turned back by the seat) within ARRIVAL_BAND
        self.seated = self.seated or m.x_v <= self.model.seat or (
            m.x_v <= self.model.seat + ARRIVAL_BAND and m.v_v >= 0.0)
        self.done = self.seated and self.to_seat
        if self.seated:
            i = self.current_for(creep_pull(self.p, self.s, m, gap), gap)
        else:
            i = self.flux_current(max(flight.tau(m.t) - self.ramp_time, 0.0) * self.slope, gap)
        self.fluxes.append(self.magnet.flux(i + self.p.magnet.pm_bias_current, gap))
        return i


def creep_pull(p: PlantParams, s: ControllerSettings, m: Measurement, gap: float) -> float:
    """Pull [N] of the upper magnet that flies the armature (valve seated) along
    v = -min(CREEP_SPEED, sqrt(v_land^2 + 2 CREEP_BRAKING gap)) into its face: eq (20)
    solved for the magnet's force with the model's springs and stem (eqs 15, 21)."""
    mech, v_land = p.mechanics, max(s.plan_landing_goal, CREEP_LANDING)
    w = math.sqrt(v_land ** 2 + 2.0 * CREEP_BRAKING * max(gap, 0.0))
    w, braking = (w, CREEP_BRAKING) if w < CREEP_SPEED else (CREEP_SPEED, 0.0)
    accel = braking + CREEP_GAIN * (-w - m.v_a)  # downward acceleration sought [m/s^2]
    comp = m.x_a - m.x_v + p.stem_precompression
    stem = max(mech.k_m * comp + mech.c_m * (m.v_a - m.v_v), 0.0) if comp > 0.0 else 0.0
    return mech.preload_force - mech.k_u * m.x_a - stem - mech.m_a * accel


@functools.lru_cache(maxsize=32)
def _seated(p: PlantParams, settings: ControllerSettings, period: float
            ) -> tuple[float, float, float, float, tuple[Row, ...], tuple[float, ...],
                       float] | None:
    """Search a seated closing on the model: the ramps (start every 0.25 ms, each slope of
    ``RAMP_SLOPES``) flown to the seat, then finer starts (0.05 ms) around the best; the
    earliest seating at or below ``plan_seating_goal`` (else the softest) first, in that
    order the first whose armature then lands without turning back. Returns (ramp_time,
    slope, seating speed, landing speed, trajectory, fluxes, seat gain), or None if none
    lands; the seat gain [N s/m] is ``seat_gain``'s."""
    goal = settings.plan_seating_goal
    settings = replace(settings, plan_max_time=SEATED_WINDOW * settings.plan_max_time)

    def to_seat(ramp: float, slope: float) -> tuple[float, float, float, float]:
        f = _flight(p, -1, settings, period,
                    _SeatedFlight(p, settings, period, ramp, slope, True), True)
        return (f.seat_time if f.seating <= goal else math.inf, f.seating, ramp, slope)

    starts = np.arange(0.0, settings.plan_max_time / SEATED_WINDOW, 2.5e-4)
    first = sorted(to_seat(r, a) for a in RAMP_SLOPES for r in starts)
    _, _, r0, _ = first[0]
    fine = [to_seat(r, a) for a in RAMP_SLOPES
            for r in np.clip(r0 + np.arange(-5, 6) * 5e-5, 0.0, None)]
    for _, seating, ramp, slope in sorted(fine + first):
        if not math.isfinite(seating):
            break
        law = _SeatedFlight(p, settings, period, ramp, slope)
        f = _flight(p, -1, settings, period, law, True)
        if math.isfinite(f.landing):
            return (ramp, slope, f.seating, f.landing, tuple(f.path), tuple(law.fluxes),
                    seat_gain(p, settings, period, ramp, slope, f.path))
    return None


SEAT_PROBE = 5.0  # N: the pull by which seat_gain probes the seated approach


def seat_gain(p: PlantParams, settings: ControllerSettings, period: float, ramp: float,
              slope: float, path: list[Row]) -> float:
    """How much pull [N] toward the face one m/s less of the armature's approach speed
    at the plan's seat needs: the seated ramp flown to the seat on the model with
    SEAT_PROBE N more and less pull on the armature (the learning law's step)."""
    x_seat = path[seat_row(path)][0]

    def speed(pull: float) -> float:  # at the first crossing of x_seat (0: none)
        f = _flight(p, -1, settings, period, _SeatedFlight(p, settings, period, ramp, slope),
                    True, pull)
        return next((-row[1] for row in f.path if row[0] <= x_seat), 0.0)

    rise = speed(SEAT_PROBE) - speed(-SEAT_PROBE)
    return 2.0 * SEAT_PROBE / rise if rise > 0.0 else math.inf


@functools.lru_cache(maxsize=32)
def _coarse(p: PlantParams, direction: int, settings: ControllerSettings, period: float
            ) -> tuple[tuple[float, float, bool, float, float], ...]:
    """(landing speed, landing time, stalls, flux, ramp) of the coarse grid of profiles:
    flown once for every landing goal (``settings`` come without one)."""
    soft = soft_capture_flux(p, settings, direction)
    return tuple((*_profile(p, direction, settings, period, f, r, soft), f, r)
                 for f in np.linspace(0.1, 1.0, 10) * soft
                 for r in np.arange(0.0, settings.plan_max_time, 0.5e-3))


QUICK_FLUX, QUICK_RAMP = 0.01, 1.25e-4  # the quick search's steps: of the flux, ramp [s]
QUICK_SPAN = (15, 12)  # steps each side of the coarse softest: flux, ramp


def quick_profile(p: PlantParams, direction: int, settings: ControllerSettings,
                  period: float, f0: float, r0: float, soft: float
                  ) -> tuple[float, float] | None:
    """(flux, ramp_time) of a quick plan: on a fine grid around the coarse softest profile
    (f0, r0), the earliest landing at or below the goal that does not stall whose flights with
    ``plan_quick_probe`` N more and less pull on the armature land at or below it too;
    None if none does.

    The landing speed is a knife edge of the profile near its stall: on the paper's
    actuator a flux 1 % lower turns a 0.05 m/s opening into no landing, and the earliest
    profile under the goal on the fine grid alone (0.105 m/s, 6.7 ms after release)
    failed 8 to 11 catches of 21 through the sensors at 4500-6000 rpm (PID; LQR up to 2,
    learning 4-5). With the 5 N probe none of 21 for any law there, the opening lands
    6.8 ms after release (the coarse search's 7.6) and at 6000 rpm the default event is
    1 deg short of the plans' flights instead of 30 (docs/results.md: the quick plans)."""
    goal, probe = settings.plan_landing_goal, settings.plan_quick_probe
    nf, nr = QUICK_SPAN
    flown = ((*_profile(p, direction, settings, period, f, r, soft), f, r)
             for f in (1.0 + np.arange(-nf, nf + 1) * QUICK_FLUX) * f0
             for r in np.clip(r0 + np.arange(-nr, nr + 1) * QUICK_RAMP, 0.0, None))
    for _, _, f, r in sorted((t, v, f, r) for v, t, stall, f, r in flown
                             if v <= goal and not stall):
        if all(_fly(p, direction, settings, period, f, r, soft, side * probe)[0] <= goal
               for side in (-1.0, 1.0)):
            return f, r
    return None


@functools.lru_cache(maxsize=32)
def _plan(p: PlantParams, direction: int, settings: ControllerSettings, period: float,
          quick: bool = False) -> tuple[float, float, float, float, tuple[Row, ...]]:
    """Search (flux, ramp time) on the model: the coarse grid, then around its softest
    profile and its softest that does not stall (a quick plan: ``quick_profile`` around
    the softest, where it finds one). Returns (flux, ramp_time, soft_flux,
    landing_speed, trajectory)."""
    goal, soft = settings.plan_landing_goal, soft_capture_flux(p, settings, direction)

    def best(flights):
        """The earliest landing at or below the goal that does not stall first, then the
        softest that does not, then the softest."""
        return min((t if speed <= goal and not stall else math.inf, stall, speed, flux, ramp)
                   for speed, t, stall, flux, ramp in flights)

    coarse = _coarse(p, direction, replace(settings, plan_landing_goal=0.0), period)
    f0, r0 = min((speed, flux, ramp) for speed, _, _, flux, ramp in coarse)[1:]
    found = quick_profile(p, direction, settings, period, f0, r0, soft) if quick else None
    if found is None:
        # a stall is a knife edge in flux: the softest profile that lands without one can
        # lie in another pocket of the grid than the softest (config/light.yaml's opening)
        centers = {(f0, r0), tuple(best(coarse)[-2:])}
        _, _, speed, f1, r1 = best(
            (*_profile(p, direction, settings, period, f, r, soft), f, r)
            for fc, rc in sorted(centers)
            for f in np.linspace(0.94, 1.06, 5) * fc
            for r in np.clip(rc + np.arange(-2, 3) * 1.25e-4, 0.0, None))
        if not math.isfinite(speed):
            raise ValueError(f'no flux profile catches the armature within '
                             f'plan_max_time = {settings.plan_max_time} s')
        found = f1, r1
    f1, r1 = found
    speed, _, path = _fly(p, direction, settings, period, f1, r1, soft)
    return f1, r1, soft, speed, tuple(path)
