"""Engine reference: crank speed and angle, valve timing, lift profiles, cylinder pressure.

Crank angle over the 720 deg four-stroke cycle, 0 deg = gas-exchange TDC (start of the
intake stroke), 360 deg = firing TDC. Angles in degrees (as on every engine test stand),
everything else SI.

Valve timing: ``open_deg`` and ``close_deg`` are the crank angles at which the valve lift
should cross half the full lift, opening and closing (as the ideal profile of Fig 7, a step
there); the events are scored against them (``timing_error_deg``). Above ``retard_rpm``
the closing's angle is retarded by ``close_retard`` per 1000 rpm (``closing_deg``: an
intake-closing map, as an ECU's cam phaser schedules it): a later intake closing at high
speed is what engines do for the inertial ram charge (Heywood, Internal Combustion Engine
Fundamentals, 2nd ed., sec. 6.3: volumetric efficiency), and at 6000 rpm the actuator's
soft flights need it (msg_docs/reference.md, feasible timing). The open command is
true while the crank angle lies in ``[open_deg, close_deg)`` (cyclically); a controller
that wants its valve on time starts each transition early, by the delay it predicts.

An EMVA is bi-positional: one transition per command edge. The ``transition`` lift
profile is a cosine swing of ``transition_time`` centred on the requested angle, by default
the actuator's free half-period (``core.actuator``): the time its springs need.

The engine's limits (not in the paper; typical of a four-valve SI engine's intake valve):
the valve may leave its seat from ``earliest_lift_deg`` (90 deg before gas-exchange TDC:
the overlap ends the exhaust stroke) and must be seated by ``latest_seat_deg`` (30 deg
before firing TDC: past it the charge is barely compressed and the piston approaches the
open valve); between landing and the next release the armature must rest ``min_dwell``.
``timing_problem`` refuses a timing that breaks them at a speed, naming the parameters.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, NamedTuple

from emva_ros.core.settings import setting, validate

if TYPE_CHECKING:
    from emva_ros.core.actuator import Actuator

CYCLE_DEG = 720.0
# the bench starts at the exhaust stroke's start: the intake valve closed, no firing
# pressure on it, its first opening half a revolution away (so it can be on time)
START_CRANK_DEG = 540.0
PROFILES = ('transition', 'smooth', 'ideal')


def transition_shape(tau: float, duration: float) -> tuple[float, float, float]:
    """Normalised cosine swing s(tau) from 0 to 1 in ``duration`` [s]: (s, ds/dt, d2s/dt2).

    The free flight of the undamped spring-mass oscillator: x = (1 - cos(pi tau/T))/2.
    """
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= duration:
        return 1.0, 0.0, 0.0
    w = math.pi / duration
    c, s = math.cos(w * tau), math.sin(w * tau)
    return 0.5 * (1.0 - c), 0.5 * w * s, 0.5 * w * w * c


def quintic_ramp(u: float) -> tuple[float, float]:
    """3-4-5 polynomial ramp from 0 to 1 on u in [0, 1] (cam-like, zero end velocity and
    acceleration): (value, d/du)."""
    u = min(max(u, 0.0), 1.0)
    return u * u * u * (10.0 - 15.0 * u + 6.0 * u * u), 30.0 * u * u * (1.0 - u) ** 2


def in_window(angle: float, open_deg: float, close_deg: float) -> bool:
    """True when ``angle`` lies in the cyclic window [open_deg, close_deg)."""
    span = (close_deg - open_deg) % CYCLE_DEG
    return (angle - open_deg) % CYCLE_DEG < span


@dataclass(frozen=True)
class EngineSettings:
    """Engine and valve-event settings (each its ROS parameter; live unless said)."""

    rpm: float = setting(3000.0, 'rpm', 100.0, 12000.0, doc='target crank speed')
    rpm_ramp: float = setting(0.0, 'rpm/s', 0.0, 1e6,
                              doc='crank acceleration toward rpm (0: jump)')
    open_deg: float = setting(10.0, 'crank deg', 0.0, 720.0,
                              doc='crank angle of the opening\'s 50 % lift')
    close_deg: float = setting(230.0, 'crank deg', 0.0, 720.0,
                               doc='crank angle of the closing\'s 50 % lift (up to '
                               'retard_rpm)')
    close_retard: float = setting(13.0, 'crank deg/1000 rpm', 0.0, 100.0,
                                  doc='the closing\'s 50 % lift this much later per 1000 '
                                  'rpm above retard_rpm (an intake-closing map)')
    retard_rpm: float = setting(3000.0, 'rpm', 0.0, 12000.0,
                                doc='crank speed above which close_retard applies')
    profile: str = setting('transition', choices=PROFILES, doc='lift reference profile')
    transition_time: float = setting(0.0, 's', 0.0, 0.1,
                                     doc='duration of the transition profile (0: the '
                                     'actuator\'s free half-period)')
    smooth_ramp_deg: float = setting(60.0, 'crank deg', 1.0, 360.0,
                                     doc='ramp of the smooth (Fig 8) profile')
    lift: float = setting(0.006, 'm', 0.0, 0.05, lo_open=True, live=False,
                          doc='full valve lift (from the plant file)')
    intake_pressure: float = setting(1.0e5, 'Pa', 1e3, 1e7, doc='manifold pressure')
    exhaust_pressure: float = setting(1.1e5, 'Pa', 1e3, 1e7, doc='exhaust back-pressure')
    compression_ratio: float = setting(10.0, '1', 2.0, 30.0, doc='compression ratio')
    polytropic_index: float = setting(1.3, '1', 1.0, 1.67, doc='polytropic index')
    peak_pressure: float = setting(5.0e6, 'Pa', 1e4, 3e7, doc='firing peak pressure')
    earliest_lift_deg: float = setting(630.0, 'crank deg', 0.0, 720.0,
                                       doc='the valve may leave its seat from here on')
    latest_seat_deg: float = setting(330.0, 'crank deg', 0.0, 720.0,
                                     doc='the valve must be seated by here')
    min_dwell: float = setting(5e-4, 's', 0.0, 0.1,
                               doc='least rest between a landing and the next release')

    def __post_init__(self) -> None:
        validate(self)

    def closing_deg(self, rpm: float) -> float:
        """Crank angle [deg] of the closing's 50 % lift at ``rpm``: ``close_deg``, retarded
        by ``close_retard`` per 1000 rpm above ``retard_rpm``."""
        retard = self.close_retard * max(rpm - self.retard_rpm, 0.0) / 1000.0
        return (self.close_deg + retard) % CYCLE_DEG

    def lead_deg(self, rpm: float) -> float:
        """Crank degrees from the start of the reference's transition to its 50 % point."""
        if self.profile == 'transition':
            return 3.0 * rpm * self.transition_time
        return 0.5 * self.smooth_ramp_deg if self.profile == 'smooth' else 0.0


def for_actuator(s: EngineSettings, act: 'Actuator') -> EngineSettings:
    """``s`` with what comes from the plant file: the lift and, where 0, the transition
    time (the actuator's free half-period)."""
    return replace(s, lift=act.lift, transition_time=s.transition_time or act.half_period)


class FlightTimes(NamedTuple):
    """When a transition happens after its release command [s]."""

    motion: float  # the armature starts to move (the release's flux has decayed)
    lead: float  # 50 % lift
    landing: float  # the armature lands on the target face
    seat: float = math.nan  # a closing: the valve meets its seat (nan: with the landing)


def free_flight(act: 'Actuator', direction: int) -> FlightTimes:
    """A spring-driven transition (``direction`` +1 opening): the release, then the free
    half-period, the closing's valve seated before the armature lands."""
    t0 = act.release_time
    if direction > 0:
        return FlightTimes(t0, t0 + act.opening_lead, t0 + act.half_period)
    return FlightTimes(t0, t0 + act.closing_lead, t0 + act.half_period, t0 + act.closing_seat)


def timing_problem(s: EngineSettings, act: 'Actuator', rpm: float,
                   opening: FlightTimes | None = None,
                   closing: FlightTimes | None = None) -> str | None:
    """Why the valve timing of ``s`` cannot be met at ``rpm`` ('name: reason', naming a
    parameter), or None; by the flights ``opening`` and ``closing`` (a controller's, on
    its model) or, without them, by the actuator's free flight.

    The valve leaves its seat ``lead - motion`` before the opening's 50 % point (not before
    ``earliest_lift_deg``); it is seated ``seat - lead`` (``landing - lead`` where the
    closing gives no seat time) after the closing's 50 % point
    (by ``latest_seat_deg``); between the opening's landing and the closing's release it
    rests ``min_dwell``.
    """
    opening = opening or free_flight(act, 1)
    closing = closing or free_flight(act, -1)
    deg = 6.0 * rpm  # crank deg per second
    rise = (opening.lead - opening.motion) * deg
    before = (s.open_deg - s.earliest_lift_deg) % CYCLE_DEG  # room before the opening
    if before > 360.0 or before < rise:
        return (f'open_deg: at {rpm:.0f} rpm the valve would leave its seat at '
                f'{(s.open_deg - rise) % CYCLE_DEG:.0f} deg, before earliest_lift_deg = '
                f'{s.earliest_lift_deg:.0f} deg (the opening takes {rise:.0f} deg from '
                f'leaving its seat to 50 % lift)')
    seated = closing.landing if math.isnan(closing.seat) else closing.seat
    fall = (seated - closing.lead) * deg
    close = s.closing_deg(rpm)
    after = (s.latest_seat_deg - close) % CYCLE_DEG
    if after > 360.0 or after < fall:
        return (f'close_deg: at {rpm:.0f} rpm the valve would be seated at '
                f'{(close + fall) % CYCLE_DEG:.0f} deg, after latest_seat_deg = '
                f'{s.latest_seat_deg:.0f} deg (the closing takes {fall:.0f} deg from 50 % '
                f'lift to the seat)')
    span = ((close - s.open_deg) % CYCLE_DEG) / deg  # s between 50 % points
    need = (opening.landing - opening.lead) + s.min_dwell + closing.lead
    if span < need:
        return (f'close_deg: at {rpm:.0f} rpm the valve is open for {span * 1e3:.2f} ms '
                f'between its 50 % points; the actuator needs '
                f'{(opening.landing - opening.lead) * 1e3:.2f} ms from the opening\'s 50 % '
                f'point to landing, min_dwell = {s.min_dwell * 1e3:.2f} ms of rest and '
                f'{closing.lead * 1e3:.2f} ms from the closing\'s command to its 50 % point '
                f'(the closing\'s 50 % point at or after '
                f'{(s.open_deg + need * deg) % CYCLE_DEG:.0f} deg; it is at {close:.0f})')
    return None


class ReferenceSample(NamedTuple):
    """One reference instant (SI, angles in deg)."""

    t: float
    rpm: float
    crank_deg: float
    cycle: int
    valve_open: bool
    lift: float
    lift_rate: float
    cylinder_pressure: float
    open_deg: float  # requested crank angle of the opening's 50 % lift
    close_deg: float  # ... of the closing's


class EngineReference:
    """Integrates crank angle from crank speed and evaluates the valve reference."""

    def __init__(self, settings: EngineSettings = EngineSettings(), crank_deg: float = 0.0,
                 t0: float = 0.0) -> None:
        if settings.profile == 'transition' and settings.transition_time <= 0.0:
            raise ValueError('transition_time: 0 must be resolved from the actuator first '
                             '(reference.for_actuator)')
        self.settings = settings
        self.rpm = settings.rpm
        self.t, self.revs_deg = t0, crank_deg  # unwrapped crank angle

    def update(self, **changes: Any) -> None:
        """Change settings live (e.g. ``update(rpm=6000, rpm_ramp=2000)``)."""
        self.settings = replace(self.settings, **changes)

    def step(self, dt: float) -> ReferenceSample:
        """Advance ``dt`` [s] and return the reference at the new instant."""
        s = self.settings
        if s.rpm_ramp > 0.0:
            delta = max(min(s.rpm - self.rpm, s.rpm_ramp * dt), -s.rpm_ramp * dt)
            self.rpm += delta
        else:
            self.rpm = s.rpm
        self.revs_deg += 6.0 * self.rpm * dt  # eq: 6 N t degrees
        self.t += dt
        return self.sample()

    def sample(self) -> ReferenceSample:
        """The reference at the current instant."""
        s, angle = self.settings, self.revs_deg % CYCLE_DEG
        close = s.closing_deg(self.rpm)
        lift, rate = self._lift(angle, close)
        return ReferenceSample(self.t, self.rpm, angle, int(self.revs_deg // CYCLE_DEG),
                               in_window(angle, s.open_deg, close), lift, rate,
                               cylinder_pressure(angle, s, self.rpm), s.open_deg, close)

    def _lift(self, angle: float, close: float) -> tuple[float, float]:
        """Reference lift [m] and its rate [m/s] at ``angle``: a transition (or ramp)
        centred on each requested angle (the closing's at ``close``)."""
        s = self.settings
        if s.profile == 'ideal':  # Fig 7
            return (s.lift if in_window(angle, s.open_deg, close) else 0.0), 0.0
        deg_per_s = 6.0 * max(self.rpm, 1e-9)
        lead = s.lead_deg(self.rpm)
        opening = in_window(angle, s.open_deg - lead, close - lead)
        # degrees past this half's 50 % point, from -lead (where its transition starts) on
        d = (angle - (s.open_deg if opening else close) + lead) % CYCLE_DEG - lead
        if s.profile == 'smooth':  # Fig 8: 3-4-5 ramps of smooth_ramp_deg
            x, dx = quintic_ramp(d / s.smooth_ramp_deg + 0.5)
            dx *= deg_per_s / s.smooth_ramp_deg
        else:
            x, dx, _ = transition_shape(d / deg_per_s + 0.5 * s.transition_time,
                                        s.transition_time)
        return (s.lift * x, s.lift * dx) if opening else (s.lift * (1 - x), -s.lift * dx)


def cylinder_volume_ratio(angle: float, cr: float, rod_ratio: float = 3.5) -> float:
    """V / V_clearance of a slider crank at ``angle`` [deg] (TDC at 0 and 360)."""
    th = math.radians(angle)
    piston = 1.0 - math.cos(th) + rod_ratio - math.sqrt(rod_ratio ** 2 - math.sin(th) ** 2)
    return 1.0 + 0.5 * (cr - 1.0) * piston


def sealing_deg(s: EngineSettings, rpm: float | None = None) -> float:
    """Crank angle [deg] at which the reference's lift profile has closed the valve: the
    closing's 50 % point plus the profile's lead, at engine speed ``rpm`` (default: the
    target ``s.rpm``; the reference passes its present speed, as for its window)."""
    rpm = s.rpm if rpm is None else rpm
    return (s.closing_deg(rpm) + s.lead_deg(rpm)) % CYCLE_DEG


def cylinder_pressure(angle: float, s: EngineSettings, rpm: float | None = None) -> float:
    """Cylinder pressure [Pa] seen by the intake valve face over the cycle, at engine
    speed ``rpm`` (default ``s.rpm``).

    Intake pressure while the intake valve is open, that is from the opening command
    until the lift profile has closed it (``sealing_deg`` at ``rpm``), and until BDC; polytropic
    compression (``polytropic_index``) from the later of BDC and that sealing; a firing
    pulse near 370 deg lifting the peak to ``peak_pressure``; polytropic expansion; the
    exhaust stroke (540-720 deg) at ``exhaust_pressure``. Enough to load the valve face
    (eq 18) realistically. (The charge is compressed only once the valve is shut: an
    open valve equalises the pressures.)
    """
    a = angle % CYCLE_DEG
    if a >= 540.0:
        return s.exhaust_pressure
    seal = sealing_deg(s, rpm)
    start = max(180.0, seal) if seal < 540.0 else 180.0
    if a < start or in_window(a, s.open_deg, seal):
        return s.intake_pressure
    cr = s.compression_ratio
    ratio = cylinder_volume_ratio(start, cr) / cylinder_volume_ratio(a, cr)
    motored = s.intake_pressure * ratio ** s.polytropic_index
    peak_motored = s.intake_pressure * (cylinder_volume_ratio(start, cr)) ** s.polytropic_index
    burn = math.exp(-0.5 * ((a - 370.0) / 20.0) ** 2)
    return motored * (1.0 + burn * max(s.peak_pressure / peak_motored - 1.0, 0.0))
