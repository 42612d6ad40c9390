"""What a flight law works with (SI): the measurement it acts on, the flight in progress,
its settings and the valve geometry of the controller's model.

Directions: ``d = +1`` for an opening (toward the lower face), ``-1`` for a closing.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from emva_ros.core.actuator import Actuator
from emva_ros.core.magnet import make_magnet
from emva_ros.core.params import PlantParams
from emva_ros.core.plant import Plant
from emva_ros.core.settings import setting, validate

if TYPE_CHECKING:
    from emva_ros.core.reference import FlightTimes

PAPER_PID_GAIN = (38020.0, 520.0, 7.85)  # eq (28), printed: K_p, K_I, K_D
PAPER_LQR_GAIN = (5230.0, 6380.0, 874.2, 829.0)  # section 5, printed


class Measurement(NamedTuple):
    """What a flight law acts on: the controller's estimate of the state (or the truth, as
    an oracle) [m, m/s, A, Wb], the estimated force on the armature the model does not
    explain [N, downward +] (0 from the oracle) and the measured supply voltage [V] (nan
    where none is measured: the oracle; the model's supply is assumed)."""

    t: float
    x_a: float
    x_v: float
    v_a: float
    v_v: float
    current_upper: float
    current_lower: float
    flux_upper: float
    flux_lower: float
    disturbance: float = 0.0
    supply: float = math.nan


class SupplyMap(NamedTuple):
    """A law's flights at other supplies than its model's (``laws.supply_map``): the
    supplies [V], how much later [s] than at the model's supply the flight crosses 50 %
    lift there, and how much earlier [s] a plan's flux ramp comes there (0 for the open
    loop)."""

    volts: np.ndarray
    delays: np.ndarray
    ramp_leads: np.ndarray


def measure(plant: Plant) -> Measurement:
    """The true state of a plant as a measurement (the oracle's, and a model's own)."""
    y = plant.y
    iu, il = plant.coil_currents()
    return Measurement(plant.t, y[0], y[1], y[2], y[3], iu, il, y[4], y[5])


@dataclass
class Flight:
    """One transition in progress: when it was released, its direction, when its lift
    should cross 50 % (None without a reference), and what the law and the sequencer
    record on the way."""

    t0: float
    direction: int  # +1 opening, -1 closing
    t_event: float | None = None
    shift: float | None = None  # plan time offset found at motion start [s]
    t50: float | None = None  # when the estimated valve crossed 50 % lift [s]
    landing: float | None = None  # estimated approach speed at contact [m/s]
    on_time: bool = False  # released at its advanced instant (not late, not by hand)
    captured: bool = False  # ended at the face (not abandoned at the timeout)
    least_gap: float = float('inf')  # the estimate's closest approach to the face [m]
    turned_back: bool = False  # the estimate fell back from its closest approach, past
    #                            mid-stroke (TURN_BACK; not a rebound at the release)
    seat_tau: float | None = None  # a seated closing: plan time [s] and estimated speed
    seat_speed: float | None = None  # [m/s] where the armature passed the plan's seat
    supply: float = float('nan')  # the sequencer's (low-passed) supply at the release [V]
    lead: float = float('nan')  # the lead [s] the sequencer predicted at the release
    rpm: float = float('nan')  # the engine speed [rpm] at the release (nan: no reference)

    def tau(self, t: float) -> float:
        """Time into the plan [s]: since the release, less the shift found when the
        armature began to move (so that a slower release does not look like a lag)."""
        return t - self.t0 - (self.shift or 0.0)


class ValveGeometry:
    """Where the valve sits for an armature position, with the stem quasi-static.

    The valve follows x_v = r x_a, r = k_m / (k_m + k_l) (valve and stem in static
    balance) until it meets its seat.
    """

    def __init__(self, p: PlantParams) -> None:
        m = p.mechanics
        self.r = m.k_m / (m.k_m + m.k_l)
        self.half, self.seat = 0.5 * p.stroke, p.seat_position
        self.lift = m.lift

    def seated(self, x: float) -> bool:
        """True where the quasi-static valve would be on its seat."""
        return self.r * x <= self.seat

    def lift_of(self, x_v: float) -> float:
        """Fraction of the full lift [1] at valve position ``x_v``."""
        return (x_v - self.seat) / self.lift

    def x_at_lift(self, fraction: float) -> float:
        """Armature position [m] at which the quasi-static valve has ``fraction`` of its
        lift."""
        return (self.seat + fraction * self.lift) / self.r


@dataclass(frozen=True)
class ControllerSettings:
    """Tunable settings of the controller (each its ROS parameter: ``setting`` names it)."""

    hold_current: float = setting(0.0, 'A', 0.0, 1000.0,
                                  doc='holding current at a pole face (0: pulls 1.5 x the '
                                  'larger face load, core.actuator)')
    catch_current: float = setting(0.0, 'A', 0.0, 1000.0,
                                   doc='open-loop catch current (0: pulls the larger face '
                                   'load at an eighth of the stroke)')
    catch_delay: float = setting(5e-4, 's', 0.0, 0.1,
                                 doc='open loop: release to catch-coil switch-on')
    flux_beta: float = setting(0.5, '1', 0.0, 1.9, lo_open=True, name='flux.beta',
                               doc='flux-loop gain per period (1 = dead-beat; below 2 stable)')
    pid_gain_source: str = setting('design', choices=('design', 'paper'),
                                   name='pid.gain_source',
                                   doc='PID: on the speed error along the plan, placed at '
                                   'pid.bandwidth; or eq (28) in time with pid.kp/ki/kd')
    pid_bandwidth: float = setting(60.0, 'Hz', 1.0, 2000.0, name='pid.bandwidth',
                                   doc='PID design: crossover of the speed loop')
    pid_integral: float = setting(0.25, '1', 0.0, 4.0, name='pid.integral',
                                  doc='PID design: integral corner as a fraction of the '
                                  'crossover (K_I = K_p x this x 2 pi pid.bandwidth)')
    pid_kp: float = setting(38020.0, 'N/m', 0.0, 1e8, name='pid.kp',
                            doc='PID (paper) proportional gain, eq (28), printed')
    pid_ki: float = setting(520.0, 'N/(m s)', 0.0, 1e12, name='pid.ki',
                            doc='PID (paper) integral gain, eq (28), printed')
    pid_kd: float = setting(7.85, 'N s/m', 0.0, 1e5, name='pid.kd',
                            doc='PID (paper) derivative gain, eq (28), printed')
    pid_tf: float = setting(2e-4, 's', 1e-6, 0.1, name='pid.tf',
                            doc='PID derivative filter time constant')
    pid_i_limit: float = setting(200.0, 'N', 0.0, 1e4, name='pid.i_limit',
                                 doc='PID anti-windup bound on the integral force')
    lqr_gain_source: str = setting('design', choices=('design', 'paper_weights', 'paper'),
                                   name='lqr.gain_source',
                                   doc="LQR gain: LQI on the model with lqr.position..force "
                                   "(Bryson's rule), control.lqr with the paper's q and R, "
                                   'or the printed K')
    lqr_position: float = setting(1e-3, 'm', 1e-7, 1e-1, name='lqr.position',
                                  doc='LQR design: acceptable position error (armature lag '
                                  'behind the plan, valve off its path)')
    lqr_velocity: float = setting(0.3, 'm/s', 1e-4, 10.0, name='lqr.velocity',
                                  doc='LQR design: acceptable armature and valve speed error')
    lqr_force: float = setting(100.0, 'N', 1e-3, 1e5, name='lqr.force',
                               doc='LQR design: acceptable feedback force')
    lqr_q: float = setting(1.18, '1', 0.0, 1e12, lo_open=True, name='lqr.q',
                           doc='paper_weights: state weight q, eq (29)')
    lqr_r: float = setting(2.18e-7, '1/N^2', 0.0, 1e3, lo_open=True, name='lqr.r',
                           doc='paper_weights: input weight R, eq (29)')
    lqr_output: str = setting('armature', choices=('armature', 'valve', 'state'),
                              name='lqr.output',
                              doc="paper_weights: C of Q = q C'C")
    disturbance_rejection: bool = setting(True, name='disturbance_rejection',
                                          doc='PID, LQR, learning: cancel the observer\'s '
                                          'estimated force on the armature')
    learning_gain: float = setting(0.3, '1', 0.0, 1.0, name='learning.gain',
                                   doc='learning: fraction of the last landing speed\'s '
                                   'excess over learning.target taken off the approach')
    # the paper's goal; sought at 0.15 m/s the learned approach sat at the stall edge: on
    # 40 drawn actuators through the sensors 36 failed catches of 800 against 8 (5 with
    # learning.step 0.3), landing p95 0.40 against 0.36 m/s (after a stall they come hard)
    learning_target: float = setting(0.23, 'm/s', 0.0, 1.0, name='learning.target',
                                     doc='learning: the estimated landing speed sought')
    # a flight that fell back stalled: the learned approach was too slow for this
    # actuator by more than its flight-to-flight scatter (0.1-0.2 m/s through the
    # sensors); at 0.15 m/s the law crept back into the stall within a few cycles
    learning_step: float = setting(0.3, 'm/s', 0.0, 1.0, name='learning.step',
                                   doc='learning: approach speed given back after a flight '
                                   'that fell back or was abandoned')
    learning_seat_step: float = setting(5.0, 'N', 0.0, 100.0, name='learning.seat_step',
                                        doc='learning, seated closings: pull added before '
                                        'the seat after a closing that passed the plan\'s '
                                        'seat late or not at all')
    learning_force_limit: float = setting(100.0, 'N', 0.0, 1e3, name='learning.force_limit',
                                          doc='learning: bound on the learned pull before '
                                          'the seat (beyond it the last good state is '
                                          'restored)')
    learning_limit: float = setting(1.0, 'm/s', 0.0, 10.0, name='learning.limit',
                                    doc='learning: bound on the learned slowdown (beyond '
                                    'it the last good state is restored)')
    capture_gap: float = setting(6e-4, 'm', 1e-6, 0.01,
                                 doc='open loop: gap at which a flight hands over to holding')
    capture_margin: float = setting(1.05, '1', 0.0, 10.0, lo_open=True,
                                    doc='closed loop: soft-capture pull / face spring load')
    plan_max_time: float = setting(0.0, 's', 0.0, 0.1,
                                   doc='closed loop: longest planned flight (0: the '
                                   "actuator's flight window, two free half-periods)")
    plan_landing_goal: float = setting(0.05, 'm/s', 0.0, 2.0,
                                       doc='closed loop: a plan lands its model at or below '
                                       'this speed as early as it can (else as softly as '
                                       'it can); higher: shorter flights, harder landings')
    plan_seating_goal: float = setting(0.0, 'm/s', 0.0, 2.0,
                                       doc='closed loop: closings planned for the valve\'s '
                                       'seat too: the model seats at or below this speed '
                                       'as early as it can, then the armature is flown '
                                       'into its face (0: the landing alone)')
    plan_quick_goal: float = setting(0.23, 'm/s', 0.0, 2.0,
                                     doc='closed loop: the landing goal of the quick plans, '
                                     'flown where the soft ones do not fit the valve event '
                                     'at the engine speed (0: never)')
    plan_quick_probe: float = setting(5.0, 'N', 0.0, 200.0, lo_open=True,
                                      doc='closed loop: a quick plan lands its model at or '
                                      'below plan_quick_goal with this much more and less '
                                      'pull on the armature too (its margin for an '
                                      'actuator unlike the model)')
    catch_timeout: float = setting(0.0, 's', 0.0, 0.1,
                                   doc='flight time after which the catch is abandoned (0: '
                                   'the flight window)')
    plan_supply_schedule: bool = setting(True, name='plan.supply_schedule',
                                         doc='closed loop: advance the plans\' flux ramp on '
                                         'a sagging measured supply (flown on the model)')
    # an engine ECU's adaptive dead time: the lead the sequencer predicts on the model
    # misses the actuator's (at 6000 rpm PID and LQR closings came 8-10 deg early: rebound
    # and holding flux after a fresh landing, which the model's settled flights lack)
    lead_learning: float = setting(0.2, '1', 0.0, 1.0, name='lead_learning',
                                   doc='plan laws (feedforward, PID, LQR, learning): '
                                   'fraction of the last flight\'s lead error (the '
                                   'estimated valve\'s 50 % crossing against the lead '
                                   'predicted at its release) taken into the release '
                                   'advance, a map over engine speed (0: off)')
    # the coil drivers switch within a period (PWM): a release needs not wait for the next
    # control period (+-1.8 crank deg at 6000 rpm). Opt-in: the plans and their catches
    # are tuned with the release on a tick, and PID lands harder at 4500-5500 rpm with it
    # (docs/robustness.md, release_subperiod; docs/results.md, timing)
    release_subperiod: bool = setting(False, name='release_subperiod',
                                      doc='release at the timed instant within the control '
                                      'period (the holding coil held over the fraction '
                                      'before it, as a PWM duty); off: on the nearest '
                                      'period')
    # catch before soft: a flight that falls behind its plan's energy gets the pull that
    # restores it over the remaining gap. Opt-in for LQR and learning: on the nominal
    # actuator at 6000 rpm it cost LQR 0.44 -> 0.51 m/s landing p95 and learning 0.28 ->
    # 0.46 m/s and a failed catch; on the robustness grid's conditions it left their
    # failed catches within 5 of 620 (docs/results.md, the catch_guard study)
    catch_guard: float = setting(0.0, '1', 0.0, 10.0, name='catch_guard',
                                 doc='LQR, learning: fraction of the kinetic energy '
                                 'missing against the plan at the armature\'s position '
                                 '(beyond 0.1 m/s) added as pull over the remaining gap '
                                 '(0: off)')
    # PID's own, 1 by default: the pull that gives back all the kinetic energy missing.
    # PID through the sensors, off -> 0.5 (docs/robustness.md then): the robustness grid
    # (101 actuators, +-40 N on the valve, 80 % supply) 1167 -> 562 failed of 2020 at 3000
    # rpm, 789 -> 274 at 6000; 30 drawn actuators 67 -> 35 of 600; the factors 24 -> 9 of
    # 120; +-40 N on the armature 1 and 3 -> 0 of 9 (a test). 0.5 -> 1 (offline, the same
    # points): the grid 562 -> 439 at 3000 rpm (within the envelope 83 -> 43), 274 -> 181
    # at 6000 (1 -> 7); 30 drawn actuators 35 -> 28 (their median landing p95 0.33 ->
    # 0.37 m/s); nominal, 6 noise seeds x 10 cycles, landing p95 within 0.01 m/s, the
    # worst closing at 3000 rpm 0.20 -> 0.25 m/s. Traced (grid, actuator 30, -39 N, 80 %):
    # openings fall behind from 1.5 ms before the 50 % point; at 0.5 the pull came too
    # late for the flux to rise at 19 V, and the armature turned back 0.47 mm short.
    # Its cost seen at 0.5: under -40 N on the valve from a cold start its closings fail 10
    # of 64 against 1 (its openings 0 against 54: test_controller.py); the stem study 0 ->
    # 2 of 80
    pid_catch_guard: float = setting(1.0, '1', 0.0, 10.0, name='pid.catch_guard',
                                     doc='PID: its catch guard, as catch_guard is '
                                     'LQR\'s and learning\'s (0: off)')
    # braking by the pull's absence near the face turns flights back: at +40 N on the
    # armature LQR cut the catching coil 30 -> 4 A 1 mm out, the springs stopped the
    # armature 0.11 mm short and the flux took about 1 ms to come back (3000 rpm, sensors).
    # 0.8 by default: 3000 rpm, sensors, off -> on: LQR on the factors (80-100 % supply x
    # -40, 0, +40 N on the valve) 15 -> 2 failed of 120, +40 N on the armature 3 -> 0 of 9;
    # PID and learning unchanged there; 30 drawn actuators and the grid's first 30 (+-40
    # N, 80 % supply, 3000 and 6000 rpm) within 2 failed catches and 0.01 m/s of landing
    # p95 for every law; nominal 600-6000 rpm mixed within the noise (docs/results.md)
    catch_floor: float = setting(0.8, '1', 0.0, 1.0, name='catch_floor',
                                 doc='PID, LQR, learning: within 0.5 mm of the face the '
                                 "feedback takes away at most (1 - this) of the plan's "
                                 'pull (0: off)')
    # a hold that does not pump its rebound: raised at full voltage while the armature
    # rebounds, the holding flux pulled it out weakly and back hard (re-contacts harder
    # than the landing). 0.85 by default: on the robustness grid (101 actuators, +-40 N,
    # supply 80 %) re-contact p95 30-55 % lower for every law, landings within 0.03 m/s,
    # failed catches 5230 -> 5159 of about 21,000 (docs/robustness.md, docs/results.md)
    hold_rebound: float = setting(0.85, '1', 0.0, 1.0, name='hold.rebound',
                                  doc='while a held armature rebounds off its face, keep '
                                  'the holding flux where it is, at least this fraction '
                                  'of the hold flux, instead of raising it (0: off)')
    blend_time: float = setting(1e-3, 's', 1e-5, 0.1, doc='bumpless blend after a law swap')

    def __post_init__(self) -> None:
        validate(self)

    def for_actuator(self, act: Actuator) -> 'ControllerSettings':
        """These settings with every 0 ("from the actuator") replaced by the actuator's
        figure; ``ValueError`` if a current exceeds what the supply can drive."""
        s = replace(self, hold_current=self.hold_current or act.hold_current,
                    catch_current=self.catch_current or act.catch_current,
                    plan_max_time=self.plan_max_time or act.flight_window,
                    catch_timeout=self.catch_timeout or act.flight_window)
        for name in ('hold_current', 'catch_current'):
            if getattr(s, name) > act.max_current:
                raise ValueError(f'{name}: {getattr(s, name):.1f} A is more than the supply '
                                 f'drives through the coil ({act.max_current:.1f} A)')
        return s


class FlightLaw:
    """Current demand of the catching coil during a flight."""

    name = 'base'
    SETUP: tuple[str, ...] = ('supply_maps',)  # the attributes ``prepare`` fills

    def __init__(self, p: PlantParams, s: ControllerSettings, period: float) -> None:
        self.p, self.s, self.period = p, s, period
        self.model = ValveGeometry(p)
        self.magnet = make_magnet(p.magnet)
        self.i_max = p.coil.supply_voltage / p.coil.resistance
        self.quick = False  # flying the quick plans (the sequencer sets it between flights)
        self.rpm = 0.0  # engine speed of the events flown (set with quick; 0 without one)
        # (direction, quick) -> the law's flights at other supplies (laws.law_supply_map)
        self.supply_maps: dict[tuple[int, bool], SupplyMap] = {}

    def start(self, flight: Flight) -> None:
        """A new flight begins (reset law state)."""

    def join(self, flight: Flight) -> None:
        """Take over a flight in progress (a live swap)."""
        self.start(flight)

    def adopt(self, old: 'FlightLaw') -> None:
        """Take over what ``old`` (this law under other settings) learned."""

    def finish(self, flight: Flight) -> None:
        """A flight ended (captured or abandoned): what it recorded is ``flight``."""

    def prepare(self) -> None:
        """Do any slow set-up now rather than in the first flight."""

    def setup(self) -> dict[str, Any]:
        """What ``prepare`` made (flight plans, predicted leads, supply maps; plain data),
        so that it can be made elsewhere (another process) and handed over."""
        return {name: getattr(self, name) for name in self.SETUP}

    def take_setup(self, setup: dict[str, Any]) -> None:
        """Take a set-up ``setup()`` gave for a law of these settings."""
        for name in self.SETUP:
            setattr(self, name, setup[name])

    def twin(self) -> 'FlightLaw':
        """A law of these settings that has learned nothing, sharing this one's slow set-up
        (to fly on a model without touching this one)."""
        return type(self)(self.p, self.s, self.period)

    def demand(self, m: Measurement, flight: Flight) -> float:
        """Catching-coil current [A] >= 0."""
        raise NotImplementedError

    def times(self, direction: int, quick: bool | None = None) -> 'FlightTimes':
        """Predicted times [s] from the release command to the armature's motion, 50 %
        lift and landing (on the model); of the quick or soft plans where a law has both
        (default: the set it flies now)."""
        raise NotImplementedError

    def quick_for(self, open_deg: float, close_deg: float, rpm: float) -> bool:
        """Whether this law flies its quick plans for the valve event (50 % points at
        ``open_deg`` and ``close_deg``) at ``rpm``; a law with one set: False."""
        return False

    def timeout(self, direction: int) -> float:
        """Flight time [s] after which a catch in ``direction`` is abandoned."""
        return self.s.catch_timeout

    def lead(self, direction: int) -> float:
        """Predicted delay [s] from the release command to 50 % lift (on the model)."""
        return self.times(direction).lead

    def flux_current(self, flux: float, gap: float) -> float:
        """Coil current [A] that carries flux linkage ``flux`` at ``gap`` (capped)."""
        i = self.magnet.current(flux, max(gap, 0.0)) - self.p.magnet.pm_bias_current
        return min(max(i, 0.0), self.i_max)

    def capture_gap(self) -> float:
        """Gap [m] below which the flight hands over to holding."""
        return self.s.capture_gap

    def current_for(self, force_toward_face: float, gap: float) -> float:
        """Invert the magnet: current [A] that pulls with ``force_toward_face`` [N]."""
        if force_toward_face <= 0.0:
            return 0.0
        i = self.magnet.current_for_force(force_toward_face, max(gap, 0.0))
        return min(i - self.p.magnet.pm_bias_current, self.i_max)
