"""The valve controller: a release-catch-hold sequencer with swappable flight laws.

Structure (as ros2_control's controller manager: one interface, switched between steps):

* ``ValveController`` runs the sequence of Fig 1 / section 3.2: hold at a pole face,
  release (flux driven to zero with -V_app), fly, catch on the other face, hold. It owns the
  phase, so a law swap never loses the sequence.
* A flight law (``core.laws``) gives the catching coil's current demand during the flight.
* Timing: given the engine reference, each transition is released early by the active
  law's predicted delay from release to 50 % lift (``law.lead``, from a settled hold; a
  plan law adds what it learnt of its lead error, ``lead_learning``), corrected by the
  holding coil's present flux (``release_shift``: a release soon after a landing starts
  sooner) and by the measured supply (``supply_delay``), so that the lift crosses 50 % at
  the requested crank angle; without a reference it follows the open command. A release
  falls on the nearest control period, or with ``release_subperiod`` at its instant
  within the period (the holding coil held over the fraction before it). Between
  flights the law is told which of its plans fit the event at the engine's speed
  (``law.quick_for``: the soft plans, or above about 4000 rpm on the paper's actuator the
  quick ones).
* A flux loop turns a current demand into a voltage: ``V = R i + beta (lambda_ref -
  lambda) / T``, clipped to +-V_app (the driver's supply, Table 1).
* A swap is bumpless: the new law's current demand is blended from the old one's over
  ``blend_time``; a law swapped out keeps what it learned, and a swap back resumes it.

Directions: ``d = +1`` for an opening (toward the lower face), ``-1`` for a closing.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from emva_ros.core.actuator import describe
from emva_ros.core.flight import (PAPER_LQR_GAIN, PAPER_PID_GAIN, ControllerSettings, Flight,
                                  Measurement, ValveGeometry, measure)
from emva_ros.core.events import TURN_BACK
from emva_ros.core.laws import LAW_CLASSES, FlightLaw, law_supply_map
from emva_ros.core.magnet import make_magnet
from emva_ros.core.params import PlantParams
from emva_ros.core.reference import (CYCLE_DEG, EngineSettings, ReferenceSample, in_window,
                                     timing_problem)
from emva_ros.core.settings import Spec

__all__ = ['CONTROLLER_TYPE', 'LAWS', 'MODELS', 'PAPER_LQR_GAIN', 'PAPER_PID_GAIN',
           'ControllerSettings', 'Measurement', 'SwitchRecord', 'ValveController',
           'ValveGeometry', 'measure']

LAWS = tuple(LAW_CLASSES)
MODELS = ('nominal', 'oracle')  # the laws' model: the design's nominal actuator, or the truth
SHIFT_DEADBAND = 2.0  # control periods: a smaller release shift is a settled hold's noise
SUPPLY_TIME = 1e-3  # s: the measured supply's low-pass (its noise, not its sag)
# m: a flight whose armature has come this close to its face when the other transition
# is due has landed (perhaps bouncing): the catch is made and the next release goes on
# time. A strict gap < 0 can miss every contact of a bouncing landing (at 6000 rpm on the
# true state the closest samples were 1-6 um off the face), and the release then waited
# for the flight's timeout: 2 ms, 75 deg late. Only a due release ends a flight this way:
# near its face an estimate can be wrong (on a drawn actuator one turned back 18 um from
# the model's face while the true armature was 0.21 mm short, still in the air), and
# handing such a flight to the hold early would lose its catch. About one control period
# of a 0.23 m/s approach. Nor while it still comes in (estimated speed toward the face, or
# a new closest approach): a flight creeping in at 0.05-0.15 m/s was released 2 um short
# and lost its catch (a speed ramp 3000 -> 6000 rpm, its opening at 4660 rpm: PID failed
# it on 2 of 8 sensor seeds without its catch guard, 3 of 8 with it; waiting, 1 and 1)
CONTACT_BAND = 2.5e-5
# m: a held armature estimated this far off its face, after the hold has seen it on the
# face, is rebounding (``hold_rebound``): four quanta of the position sensor, a fifth of
# the 50 um within which the observer takes an armature to be held
REBOUND_GAP = 1e-5
CONTROLLER_TYPE = Spec('controller_type', 'pid', choices=LAWS, doc='flight law')


@dataclass
class SwitchRecord:
    """A law swap: when, from, to."""

    t: float
    old: str
    new: str


class ValveController:
    """The sequencer plus the active flight law; ``step`` gives (V_upper, V_lower) [V]."""

    def __init__(self, p: PlantParams, settings: ControllerSettings = ControllerSettings(),
                 law: str | FlightLaw = 'pid', period: float = 1e-4, phase: str = 'closed',
                 setup: Callable[[FlightLaw], None] | None = None) -> None:
        self.actuator = describe(p)
        # makes a law's slow set-up: here (its prepare), or e.g. in another process
        self.setup: Callable[[FlightLaw], None] = setup or (lambda law: law.prepare())
        self.p, self.settings, self.period = p, settings.for_actuator(self.actuator), period
        self.magnet = make_magnet(p.magnet)
        self.half = 0.5 * p.stroke
        self.phase = phase
        self.flight: Flight | None = None
        self.laws: dict[str, FlightLaw] = {}  # every law used, kept for a swap back
        # a law instance is flown as it is (how the laws fly themselves on the model)
        self.law = law if isinstance(law, FlightLaw) else self._make_law(law, self.settings)
        self.laws[self.law.name] = self.law
        self.blend: tuple[float, float] | None = None  # (switch time, current offset)
        self.last_demand = 0.0
        self.switches: list[SwitchRecord] = []
        self.finished: list[tuple[str, Flight]] = []  # (law, flight) ended; drained by users
        self.holding_flux: float | None = None  # estimated flux of the holding coil [Wb]
        self.touched = False  # the hold has seen its armature on the face since the flight
        self._hold_flux = (-1.0, 0.0)  # (hold current [A], its settled flux [Wb])
        self.supply = p.coil.supply_voltage  # measured supply [V] (the model's if none)
        # (direction, fraction of the period still held) of a release within this period
        self._mix: tuple[int, float] | None = None

    def _make_law(self, name: str, settings: ControllerSettings,
                  ready: bool = True) -> FlightLaw:
        """A law (its gains designed and checked); with ``ready`` its slow set-up (flight
        plans, predicted leads) done too (``setup``), else left to the caller."""
        if name not in LAW_CLASSES:
            raise ValueError(f'controller_type must be one of {list(LAWS)}, got {name!r}')
        law = LAW_CLASSES[name](self.p, settings, self.period)
        if ready:
            self.setup(law)
        return law

    # -- live changes -------------------------------------------------------------------
    def prepare(self, name: str, ready: bool = True, **changes: Any
                ) -> tuple[ControllerSettings, FlightLaw]:
        """The settings and the law (with ``ready``, its slow set-up done; else the caller
        runs ``setup(law)``, e.g. off the control loop) of a swap to ``name`` and/or a
        change of settings, not yet in effect; ``ValueError`` if they cannot be built.
        A law used before with the same settings is resumed with what it learned; one
        rebuilt for new settings takes over what its predecessor learned where it can."""
        settings = replace(self.settings, **changes).for_actuator(self.actuator) if changes \
            else self.settings
        old = self.laws.get(name)
        if old is not None and old.s == settings:
            return settings, old
        law = self._make_law(name, settings, ready)
        if old is not None:
            law.adopt(old)
        return settings, law

    def install(self, prepared: tuple[ControllerSettings, FlightLaw], t: float) -> None:
        """Put a prepared law in effect at time ``t`` [s]. A swap in flight is bumpless (the
        demand is blended from the old law's); a retune of the same law is not blended."""
        settings, law = prepared
        if law is self.law:
            self.settings = settings
            return
        law.quick, law.rpm = self.law.quick, self.law.rpm  # the same until the next hold
        if self.flight is not None:
            law.join(self.flight)
        if law.name != self.law.name:
            self.blend = (t, self.last_demand) if self.flight is not None else None
            self.switches.append(SwitchRecord(t, self.law.name, law.name))
        self.settings, self.law = settings, law
        self.laws[law.name] = law

    def select(self, name: str, t: float) -> None:
        """Swap the flight law (bumpless: the demand is blended from the old law's)."""
        self.install(self.prepare(name), t)

    def configure(self, **changes: Any) -> None:
        """Change settings (e.g. gains); the active law is rebuilt with them (LQR redesigned).

        Raises ``ValueError`` (and changes nothing) if the law cannot be built.
        """
        self.install(self.prepare(self.law.name, **changes), 0.0)

    # -- control ------------------------------------------------------------------------
    def step(self, m: Measurement, valve_open: bool, ref: ReferenceSample | None = None
             ) -> tuple[float, float]:
        """Voltages for the next period from measurement ``m``, the open command and (when
        there is one) the engine reference, by which the transitions are timed."""
        # the flux of the coil that will hold the armature at the next release: a release
        # from a fresh landing (catch flux) starts sooner than from a settled hold
        self.holding_flux = (m.flux_lower if self.phase in ('open', 'opening')
                             else m.flux_upper)
        if m.supply > 0.0:  # measured, low-passed (nan or absent: keep the model's)
            self.supply += min(self.period / SUPPLY_TIME, 1.0) * (m.supply - self.supply)
        if ref is not None and self.flight is None:  # the plans that fit the event
            self.law.quick = self.law.quick_for(ref.open_deg, ref.close_deg, ref.rpm)
            self.law.rpm = ref.rpm
        self._advance_phase(m, self.command(valve_open, ref), ref)
        hold = self.settings.hold_current
        gap_u, gap_l = max(m.x_a + self.half, 0.0), max(self.half - m.x_a, 0.0)
        # holding: the flux of the hold current when seated (pulls a captured armature in);
        # releasing or idle coil: the flux of zero coil current
        if self.phase == 'closed':
            (iu, gu), (il, gl) = (hold, 0.0), (0.0, gap_l)
        elif self.phase == 'open':
            (iu, gu), (il, gl) = (0.0, gap_u), (hold, 0.0)
        else:
            assert self.flight is not None, 'in flight without a flight'
            demand = self._flight_demand(m, self.flight)
            iu, il = (0.0, demand) if self.flight.direction > 0 else (demand, 0.0)
            gu, gl = gap_u, gap_l
        vu = self._flux_voltage(iu, gu, m.current_upper, m.flux_upper)
        vl = self._flux_voltage(il, gl, m.current_lower, m.flux_lower)
        if self.phase == 'closed' and self._rebounding(gap_u):
            vu = self._drive(self._rebound_flux(m.flux_upper, hold), m.current_upper,
                             m.flux_upper)
        elif self.phase == 'open' and self._rebounding(gap_l):
            vl = self._drive(self._rebound_flux(m.flux_lower, hold), m.current_lower,
                             m.flux_lower)
        if self._mix is not None:  # released within this period (release_subperiod)
            (d, phi), self._mix = self._mix, None
            if d > 0:
                vu += phi * (self._flux_voltage(hold, 0.0, m.current_upper, m.flux_upper) - vu)
            else:
                vl += phi * (self._flux_voltage(hold, 0.0, m.current_lower, m.flux_lower) - vl)
        return vu, vl

    def timing_problem(self, engine: EngineSettings, rpm: float) -> str | None:
        """Why the active law cannot meet the engine's valve timing at ``rpm`` with the
        flights it plans on the model for it (``reference.timing_problem``), or None."""
        quick = self.law.quick_for(engine.open_deg, engine.closing_deg(rpm), rpm)
        return timing_problem(engine, self.actuator, rpm, opening=self.law.times(1, quick),
                              closing=self.law.times(-1, quick))

    def lead(self, direction: int) -> float:
        """Time [s] from a transition's release to its 50 % lift, as predicted now: the
        law's lead, corrected by the release's delay from the present holding flux
        (``release_shift``) and by the measured supply (``supply_delay``)."""
        return (self.law.lead(direction) + self.supply_delay(direction)
                + self.release_shift(direction))

    def lead_deg(self, direction: int, rpm: float) -> float:
        """Crank degrees by which a transition's command comes before its requested angle:
        ``lead`` and half a period (released in the nearest control period), or with
        ``release_subperiod`` a whole one (in the period that holds the instant, at it)."""
        slack = 1.0 if self.settings.release_subperiod else 0.5
        return 6.0 * rpm * (self.lead(direction) + slack * self.period)

    def release_shift(self, direction: int) -> float:
        """How much later [s] than from a settled hold the armature starts to move if
        released now: the holding coil's estimated flux is above or below the settled
        hold flux, and the release drives it down at -(V + R i_hold) (eq 6, V the measured
        supply). Negative (sooner) right after a landing, while the catch flux is still
        below the hold flux; never more than the law's motion time sooner; 0 within
        ``SHIFT_DEADBAND`` periods (a settled hold's estimate noise, and on an actuator
        unlike the model a hold flux unlike the model's)."""
        if self.holding_flux is None:
            return 0.0
        c, hold = self.p.coil, self.settings.hold_current
        shift = (self.holding_flux - self._settled_hold_flux(hold)) / (
            self.supply + c.resistance * hold)
        if abs(shift) < SHIFT_DEADBAND * self.period:
            return 0.0
        return max(shift, -self.law.times(direction).motion)

    def supply_delay(self, direction: int) -> float:
        """How much later [s] than at the model's supply the active law's flight crosses
        50 % lift at the measured supply: a sagging supply releases the holding coil and
        raises the catching coil's flux more slowly (eq 6). Interpolated in the law's
        supply map (``laws.law_supply_map``: the law flown on its model at 60-120 % supply
        by ``law.prepare``, a plan's ramp advanced there as it will be flown), as an engine
        ECU compensates its injectors' dead time for the battery voltage."""
        sm = law_supply_map(self.law, direction, self.law.quick)
        return float(np.interp(self.supply, sm.volts, sm.delays))

    def command(self, valve_open: bool, ref: ReferenceSample | None) -> bool:
        """The open command the sequencer acts on: the reference's window, each edge
        advanced by the law's lead; the plain command without a reference."""
        if ref is None:
            return valve_open
        return in_window(ref.crank_deg, ref.open_deg - self.lead_deg(+1, ref.rpm),
                         ref.close_deg - self.lead_deg(-1, ref.rpm))

    def _flight_demand(self, m: Measurement, flight: Flight) -> float:
        demand = self.law.demand(m, flight)
        if self.blend is not None:
            t_s, old = self.blend
            w = 1.0 - (m.t - t_s) / self.settings.blend_time
            if w <= 0.0:
                self.blend = None
            else:
                demand = max(demand + w * (old - demand), 0.0)
        self.last_demand = demand
        return demand

    def _advance_phase(self, m: Measurement, valve_open: bool,
                       ref: ReferenceSample | None) -> None:
        if self.flight is not None:
            self._follow(m, valve_open)
        if self.phase == 'closed' and valve_open:
            self._start(m, +1, 'opening', ref)
        elif self.phase == 'open' and not valve_open:
            self._start(m, -1, 'closing', ref)

    def _follow(self, m: Measurement, valve_open: bool) -> None:
        """Follow the flight in progress; end it at its face (captured: at contact, or
        within ``CONTACT_BAND`` and no longer coming in when the other transition is due)
        or at its timeout."""
        f = self.flight
        assert f is not None
        gap = self.half - m.x_a if f.direction > 0 else m.x_a + self.half
        due = valve_open != (f.direction > 0)
        closer = gap < f.least_gap  # a new closest approach
        coming_in = closer or f.direction * m.v_a > 0.0
        captured = gap < self.law.capture_gap() or (due and f.least_gap < CONTACT_BAND
                                                     and not coming_in)
        if closer:
            f.least_gap = gap
        elif gap > f.least_gap + TURN_BACK and f.least_gap < self.half:
            # fell back on its way in, past mid-stroke (a release from a fresh landing
            # starts on a bouncing armature: a rebound there is not a stall)
            f.turned_back = True
        if captured or m.t - f.t0 > self.law.timeout(f.direction):
            f.captured = captured
            self.touched = False
            self.phase = 'open' if f.direction > 0 else 'closed'
            self.flight, self.blend, self.last_demand = None, None, 0.0
            self.law.finish(f)
            self.finished.append((self.law.name, f))

    def _start(self, m: Measurement, direction: int, phase: str,
               ref: ReferenceSample | None) -> None:
        t_event = None
        if ref is not None:  # when the 50 % lift is requested
            target = ref.open_deg if direction > 0 else ref.close_deg
            ahead = (target - ref.crank_deg + 0.5 * CYCLE_DEG) % CYCLE_DEG - 0.5 * CYCLE_DEG
            t_event = m.t + ahead / (6.0 * max(ref.rpm, 1e-9))
        lead = math.nan if t_event is None else self.lead(direction)  # timed by the engine
        t0 = m.t
        if self.settings.release_subperiod and t_event is not None:
            # the fraction of this period before the release instant is still held (the
            # holding coil's voltages mixed as a PWM duty): the flight starts there
            phi = min(max((t_event - lead - m.t) / self.period, 0.0), 1.0)
            t0, self._mix = m.t + phi * self.period, (direction, phi)
        flight = Flight(t0, direction, t_event, supply=self.supply, lead=lead,
                        rpm=math.nan if ref is None else ref.rpm)
        flight.on_time = t_event is not None and t_event - m.t >= lead - 1.5 * self.period
        self.phase, self.flight = phase, flight
        self.law.start(self.flight)

    def _rebounding(self, gap: float) -> bool:
        """Whether the held armature (estimated ``gap`` [m] off its face) is rebounding:
        off by more than ``REBOUND_GAP`` after the hold has seen it on the face, with
        ``hold_rebound`` on. Records the sight (``touched``, cleared when a flight ends):
        call it once a period in a held phase."""
        if self.settings.hold_rebound <= 0.0:
            return False
        if gap <= REBOUND_GAP:
            self.touched = True
        return self.touched and gap > REBOUND_GAP

    def _rebound_flux(self, flux: float, hold: float) -> float:
        """Flux [Wb] to hold a rebounding armature at: its present flux, at least
        ``hold_rebound`` of the hold flux. Raised during the rebound at full voltage, as the
        hold does, the flux pulls it out weakly and back hard (traced, the plan alone at
        3000 rpm: 670-980 N out, 1050-1080 N back, a 0.33 m/s landing back at 0.82 m/s);
        kept, the pull is the same both ways and the face's restitution damps it. The floor
        keeps a hold whose flux is low (a catch from short) from letting go."""
        return max(flux, self.settings.hold_rebound * self._settled_hold_flux(hold))

    def _settled_hold_flux(self, hold: float) -> float:
        """Flux [Wb] of the hold current ``hold`` [A] with the armature on its face (eq 7
        or 8 at gap 0), computed once per hold current."""
        if self._hold_flux[0] != hold:
            self._hold_flux = (hold, self.magnet.flux(hold + self.p.magnet.pm_bias_current,
                                                      0.0))
        return self._hold_flux[1]

    def _flux_voltage(self, current_ref: float, gap: float, current: float,
                      flux: float) -> float:
        """Flux loop (eq 6 discretised): drive lambda to the flux of ``current_ref``."""
        return self._drive(self.magnet.flux(current_ref + self.p.magnet.pm_bias_current, gap),
                           current, flux)

    def _drive(self, lam_ref: float, current: float, flux: float) -> float:
        """Coil voltage [V] that drives the flux ``flux`` toward ``lam_ref`` [Wb] (eq 6
        discretised, gain ``flux.beta`` per period), within the supply."""
        c = self.p.coil
        v = c.resistance * current + self.settings.flux_beta * (lam_ref - flux) / self.period
        return min(max(v, -c.supply_voltage), c.supply_voltage)
