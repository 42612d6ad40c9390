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
``plan_landing_goal``, else the softest, within ``plan_max_time``. The softer the goal, the
longer the final approach: on the paper's actuator the opening plan lands at 0.078 m/s
8.7 ms after its release with the default 0.05 m/s goal, at 0.207 m/s after 7.6 ms with
the paper's 0.23 m/s (docs/robustness.md, ``landing_goal``). The model's trajectory under
the chosen profile (armature and valve, position and velocity, lift) is the reference.
"""
from __future__ import annotations

import functools
import math
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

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


class FlightPlan:
    """The plan of one direction: flux feed-forward and reference trajectory."""

    def __init__(self, p: PlantParams, direction: int, s: ControllerSettings,
                 period: float) -> None:
        self.direction, self.period = direction, period
        (self.flux, self.ramp_time, self.soft_flux, self.landing_speed,
         self.table) = _plan(p, direction, plan_settings(s), period)
        self.duration = len(self.table) * period
        lift = [row[4] for row in self.table]
        fractions = lift if direction > 0 else [1.0 - x for x in lift]
        k50 = next((k for k, f in enumerate(fractions) if f >= 0.5), len(fractions) - 1)
        self.lead = k50 * period  # release command to 50 % lift on the model [s]
        # how far toward the target the plan has come by each step (never back)
        self._reach = np.maximum.accumulate([direction * row[0] for row in self.table])
        self._reach = self._reach + np.arange(len(self._reach)) * 1e-12  # strictly rising
        self._steps = np.arange(len(self._reach), dtype=float)
        start = self.table[0][0]
        self.motion_time = period * next(
            (k for k, row in enumerate(self.table)
             if direction * (row[0] - start) >= MOTION), len(self.table) - 1)

    def flux_at(self, tau: float) -> float:
        """Planned catch-coil flux [Wb] ``tau`` seconds into the plan."""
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


def plan_settings(s: ControllerSettings) -> ControllerSettings:
    """Only what the plan depends on (so a gain change does not re-plan)."""
    return ControllerSettings(hold_current=s.hold_current, flux_beta=s.flux_beta,
                              capture_margin=s.capture_margin, plan_max_time=s.plan_max_time,
                              plan_landing_goal=s.plan_landing_goal,
                              catch_timeout=s.catch_timeout)


class _ProfileFlight(FlightLaw):
    """A catching coil following a fixed flux profile (how a plan is flown on the model)."""

    name = '_profile'

    def __init__(self, p: PlantParams, s: ControllerSettings, period: float, flux: float,
                 ramp_time: float, soft_flux: float) -> None:
        super().__init__(p, s, period)
        self.flux, self.ramp_time, self.soft_flux = flux, ramp_time, soft_flux

    def demand(self, m: Measurement, flight: Flight) -> float:
        lam = profile_flux(flight.tau(m.t), self.flux, self.ramp_time, self.soft_flux)
        return self.flux_current(lam, self.model.half - flight.direction * m.x_a)

    def capture_gap(self) -> float:
        return 0.0  # hold from contact on

    def times(self, direction: int, quick: bool | None = None) -> FlightTimes:
        return FlightTimes(0.0, 0.0, 0.0)  # flown on its own clock: nothing to advance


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


def _fly(p: PlantParams, direction: int, settings: ControllerSettings, period: float,
         flux: float, ramp: float, soft: float) -> tuple[float, float, list[Row]]:
    """(landing speed, landing time, trajectory) of the profile (flux, ramp, then the
    soft-capture flux ``soft``) on the model (inf, inf if it does not land within
    plan_max_time)."""
    target = 'lower_pole' if direction > 0 else 'upper_pole'
    geo = ValveGeometry(p)
    law = _ProfileFlight(p, settings, period, flux, ramp, soft)
    plant, ctl = model_flight(p, settings, law, period, direction)
    path: list[Row] = []
    for k in range(int(round(settings.plan_max_time / period))):
        y = plant.y
        path.append((y[0], y[2], y[1], y[3], geo.lift_of(y[1])))
        hits = [i for i in plant.step(*ctl.step(measure(plant), direction > 0))
                if i.surface == target]
        if hits:
            y = plant.y
            path.append((direction * geo.half, 0.0, y[1], y[3], geo.lift_of(y[1])))
            return hits[0].speed, (k + 1) * period, path
    return math.inf, math.inf, path


@functools.lru_cache(maxsize=32)
def _coarse(p: PlantParams, direction: int, settings: ControllerSettings, period: float
            ) -> tuple[tuple[float, float, float, float], ...]:
    """(landing speed, landing time, flux, ramp) of the coarse grid of profiles: flown
    once for every landing goal (``settings`` come without one)."""
    soft = soft_capture_flux(p, settings, direction)
    return tuple((*_fly(p, direction, settings, period, f, r, soft)[:2], f, r)
                 for f in np.linspace(0.1, 1.0, 10) * soft
                 for r in np.arange(0.0, settings.plan_max_time, 0.5e-3))


@functools.lru_cache(maxsize=32)
def _plan(p: PlantParams, direction: int, settings: ControllerSettings, period: float
          ) -> tuple[float, float, float, float, tuple[Row, ...]]:
    """Search (flux, ramp time) on the model: the coarse grid, then around its best.
    Returns (flux, ramp_time, soft_flux, landing_speed, trajectory)."""
    goal, soft = settings.plan_landing_goal, soft_capture_flux(p, settings, direction)

    def best(flights):
        """The earliest landing at or below the goal first, then the softest."""
        return min((t if speed <= goal else math.inf, speed, flux, ramp)
                   for speed, t, flux, ramp in flights)

    _, _, f0, r0 = best(_coarse(p, direction, replace(settings, plan_landing_goal=0.0),
                                period))
    _, speed, f1, r1 = best((*_fly(p, direction, settings, period, f, r, soft)[:2], f, r)
                            for f in np.linspace(0.94, 1.06, 5) * f0
                            for r in np.clip(r0 + np.arange(-2, 3) * 1.25e-4, 0.0, None))
    if not math.isfinite(speed):
        raise ValueError(f'no flux profile catches the armature within '
                         f'plan_max_time = {settings.plan_max_time} s')
    speed, _, path = _fly(p, direction, settings, period, f1, r1, soft)
    return f1, r1, soft, speed, tuple(path)
