"""State estimation from the sensors a real actuator has (``core.sensors``), SI.

The controller's model of the actuator (a ``Plant`` of its own parameters, the nominal
design unless told otherwise) predicts each period from the voltages it applied; the
prediction is corrected by what is measured:

* flux linkage: predicted by eq (6) (the integral of V - R i, with the resistance
  estimate), pulled toward the model's flux at the measured current and the estimated gap
  with the time constant ``flux_time`` (the integral alone drifts with a wrong R);
* resistance: while a coil holds at a face (current above 1 A, held ``HOLD_SETTLE``, no
  motion), V = R i, low-passed with ``resistance_time`` and kept
  within ``R_RANGE`` of the model's;
* armature and valve motion and a disturbance force on the armature, in flight: a
  steady-state Kalman gain of the discretized linear model, eq (23), augmented with the
  force (a random walk) and the sensor's filter and delay line, corrects the prediction
  by the position innovation;
* held at a face (the model's armature pressed into it, and the reading within
  ``HELD_AGREEMENT`` of that face): the armature is where the face is, so the reading
  there calibrates the sensor's offset (time constant ``offset_time``, at most
  ``MAX_OFFSET``) instead of moving the estimate, as production controllers learn their
  end stops. A reading that disagrees means the armature has left: the estimate is
  corrected as in flight.

``update`` returns the ``Measurement`` the flight laws act on. ``OracleEstimator`` is the
same interface on the true state (``sensing: oracle``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm, solve_discrete_are

from emva_ros.core import linear
from emva_ros.core.flight import Measurement
from emva_ros.core.magnet import make_magnet
from emva_ros.core.params import PlantParams
from emva_ros.core.plant import LL, LU, VA, VV, XA, XV, Plant, Signals
from emva_ros.core.sensors import Reading, SensorSettings
from emva_ros.core.settings import setting, validate

SENSING = ('sensors', 'oracle')


@dataclass(frozen=True)
class ObserverSettings:
    """Tuning of the state estimate (each a controller-node parameter)."""

    flux_time: float = setting(1e-4, 's', 1e-5, 10.0, name='observer.flux_time',
                               doc='flux: time constant of the pull toward the current map')
    resistance_time: float = setting(0.02, 's', 1e-4, 100.0, name='observer.resistance_time',
                                     doc='coil resistance: time constant of the estimate '
                                     'while holding')
    force_noise: float = setting(2e4, 'N/s^0.5', 1.0, 1e8, name='observer.force_noise',
                                 doc='Kalman design: rate noise of the disturbance force')
    # 3e5 N: the design trusts the position reading (its velocity is the reading's
    # difference, about 0.05 m/s rms at the default sensor). A believable force (30 N, with
    # force_noise 1e3) halves the estimate's errors but stalls LQR openings (docs/results.md)
    accel_noise: float = setting(3e5, 'N', 0.0, 1e7, name='observer.accel_noise',
                                 doc='Kalman design: unmodelled force on each mass per period')
    offset_time: float = setting(0.01, 's', 1e-4, 100.0, name='observer.offset_time',
                                 doc='position sensor offset: time constant of its '
                                 'calibration while holding')

    def __post_init__(self) -> None:
        validate(self)


def sensor_chain(sensor: SensorSettings, period: float) -> tuple[float, int]:
    """(alpha, delay in periods) of the position sensor: s_k = s_k-1 + alpha (x_k - s_k-1),
    read ``delay`` periods late (``core.sensors.SensorModel``)."""
    if sensor.ideal:
        return 1.0, 0
    alpha = 1.0 - math.exp(-2.0 * math.pi * sensor.position_bandwidth * period)
    return alpha, int(round(sensor.position_delay / period))


def kalman_gain(p: PlantParams, period: float, sensor: SensorSettings,
                s: ObserverSettings) -> np.ndarray:
    """Steady-state Kalman gain of [x_a, x_v, v_a, v_v, f_a, s_0 .. s_d] from the position
    reading: the linear model of eq (23) discretized with zero-order hold, a disturbance
    force f_a on the armature (random walk), the sensor's first-order filter s_0 and its
    delay line s_1 .. s_d (the reading is s_d)."""
    alpha, d = sensor_chain(sensor, period)
    a4, b4, _, _ = linear.state_matrices(p)
    a = np.zeros((5, 5))
    a[:4, :4], a[:4, 4] = a4, b4[:, 0]  # the disturbance acts like a force on the armature
    ad5 = expm(a * period)
    n = 5 + d + 1
    ad = np.zeros((n, n))
    ad[:5, :5] = ad5
    ad[5, :5] = alpha * ad5[0, :]  # s_0' = (1 - alpha) s_0 + alpha x_a'
    ad[5, 5] = 1.0 - alpha
    for j in range(1, d + 1):
        ad[5 + j, 4 + j] = 1.0
    c = np.zeros((1, n))
    c[0, 5 + d] = 1.0
    m = p.mechanics
    q = np.zeros((n, n))
    # a force f for one period changes a mass's velocity by f T / m
    q[2, 2] = (s.accel_noise * period / m.m_a) ** 2
    q[3, 3] = (s.accel_noise * period / m.m_v) ** 2
    q[4, 4] = s.force_noise ** 2 * period
    noise = math.hypot(sensor.position_noise, sensor.position_quantum / math.sqrt(12.0))
    r = np.array([[max(noise, 1e-7) ** 2]])
    pp = solve_discrete_are(ad.T, c.T, q, r)
    return pp @ c.T / float((c @ pp @ c.T + r)[0, 0])


ESTIMATION_CONTACT = 2e7  # N/m: the observer's faces and seat
HELD_DEPTH = 2e-6  # m into the observer's face: held (15 um at a 300 N hold)
HELD_AGREEMENT = 5e-5  # m: held only while the reading agrees with the face this closely
MAX_OFFSET = 2e-4  # m: the largest sensor offset the calibration may learn
HOLD_SETTLE = 2e-3  # s: a hold this old has its flux at the hold level (R from V/i)
R_RANGE = (0.5, 2.0)  # of the model's resistance: -60 C to +250 C of copper, the bounds
#                       of a believable coil temperature


def estimation_model(p: PlantParams) -> PlantParams:
    """The controller's model as its observer runs it: contacts softened to
    ESTIMATION_CONTACT (a correction of a few micrometres into a stiff face would make
    kilonewtons and a velocity jump), plain RK4 steps (no impact refinement needed)."""
    c = p.contact
    k = min(c.face_stiffness, ESTIMATION_CONTACT), min(c.seat_stiffness, ESTIMATION_CONTACT)
    return p.replace(contact={'face_stiffness': k[0], 'seat_stiffness': k[1]},
                     solver={'contact_substeps': p.solver.substeps})


class Observer:
    """Estimates the actuator's state from its sensors with a model of it."""

    def __init__(self, model: PlantParams, period: float, sensor: SensorSettings,
                 settings: ObserverSettings = ObserverSettings()) -> None:
        self.p, self.period, self.s = model, period, settings
        self.model = Plant(estimation_model(model), period)
        self.magnet = make_magnet(model.magnet)
        self.half = 0.5 * model.stroke
        self.gain = kalman_gain(model, period, sensor, settings)[:, 0]
        self.alpha, delay = sensor_chain(sensor, period)
        self.chain = np.zeros(delay + 1)  # the sensor's filter output, then its delay line
        self.resistance = model.coil.resistance  # estimate, both coils alike [ohm]
        self.force = 0.0  # disturbance estimate on the armature [N]
        self._kappa = min(period / settings.flux_time, 1.0)
        self._rho = min(period / settings.resistance_time, 1.0)
        self._omega = min(period / settings.offset_time, 1.0)
        self.offset = 0.0  # position sensor offset estimate [m]
        self._held_since = 0.0  # when the present hold began [s]
        self.held: int = 0  # -1 held at the upper face, +1 at the lower, 0 in flight
        self.t = 0.0

    def reset(self, pose: str, current_upper: float, current_lower: float, t0: float) -> None:
        """Start where the actuator starts (the model's equilibrium at ``pose``)."""
        self.model.reset(pose, current_upper=current_upper, current_lower=current_lower,
                         t0=t0)
        self.t, self.force = t0, 0.0
        self.chain[:] = self.model.y[XA]

    def update(self, r: Reading, t: float) -> Measurement:
        """The estimate at ``t`` from the reading taken then (and the voltages applied in
        the period that ended)."""
        model, y = self.model, self.model.y
        chain = self.chain
        if t > self.t + 0.5 * self.period:  # predict over the period that ended
            model.supply = max(r.supply, 1e-3)
            model.step(r.voltage_upper, r.voltage_lower)
            self.t = t
            y = model.y
            chain[1:] = chain[:-1].copy()
            chain[0] += self.alpha * (y[XA] - chain[0])
        held = self._held(y, r.x_a)
        if held != self.held:
            self._held_since = t
        self.held = held
        self._correct_flux(y, r)
        if self.held:  # at the face: the reading's offset, not the estimate, is corrected
            self.offset += self._omega * (r.x_a - self.held * self.half - self.offset)
            self.offset = min(max(self.offset, -MAX_OFFSET), MAX_OFFSET)
        else:
            innovation = r.x_a - self.offset - chain[-1]
            k = self.gain
            y[XA] += k[0] * innovation
            y[XV] += k[1] * innovation
            y[VA] += k[2] * innovation
            y[VV] += k[3] * innovation
            self.force += k[4] * innovation
            chain += k[5:] * innovation
            model.set_armature_force(self.force)
        if not np.all(np.isfinite(y[:6])):  # never hand a controller a non-finite estimate
            self._restart(r)
        return Measurement(t, y[XA], y[XV], y[VA], y[VV], r.current_upper, r.current_lower,
                           y[LU], y[LL], self.force, r.supply)

    def _held(self, y: np.ndarray, reading: float) -> int:
        """-1 or +1 where the model's armature is pressed into the upper or lower face
        (clearly past its contact) and the reading agrees it is there, else 0."""
        face = -1 if y[XA] + self.half < -HELD_DEPTH else \
            1 if self.half - y[XA] < -HELD_DEPTH else 0
        if face and abs(reading - self.offset - face * self.half) > HELD_AGREEMENT:
            return 0
        return face

    def _restart(self, r: Reading) -> None:
        """Start again at rest where the sensor reads the armature, fluxes from the
        currents (after a divergence)."""
        y = self.model.y
        y[:] = 0.0
        y[XA] = min(max(r.x_a - self.offset, -self.half), self.half)
        y[XV] = self.model.params.seat_position if y[XA] < 0.0 else 0.0
        ipm = self.p.magnet.pm_bias_current
        y[LU] = self.magnet.flux(r.current_upper + ipm, y[XA] + self.half)
        y[LL] = self.magnet.flux(r.current_lower + ipm, self.half - y[XA])
        self.force = 0.0
        self.chain[:] = y[XA]
        self.model.set_armature_force(0.0)

    def _correct_flux(self, y: np.ndarray, r: Reading) -> None:
        ipm = self.p.magnet.pm_bias_current
        for k, (current, volts, gap) in enumerate((
                (r.current_upper, r.voltage_upper, y[XA] + self.half),
                (r.current_lower, r.voltage_lower, self.half - y[XA]))):
            idx = LU if k == 0 else LL
            mapped = self.magnet.flux(current + ipm, max(gap, 0.0))
            y[idx] += self._kappa * (mapped - y[idx])
            settled = self.held and self.t - self._held_since >= HOLD_SETTLE
            if current > 1.0 and settled and self.held == (1 if k else -1):
                # holding, settled: V = R i (a flux still moving to the hold level would
                # read its d(lambda)/dt as resistance)
                r_now = min(max(volts / current, R_RANGE[0] * self.p.coil.resistance),
                            R_RANGE[1] * self.p.coil.resistance)
                self.resistance += self._rho * (r_now - self.resistance)
        self.model.set_resistance(self.resistance)


class OracleEstimator:
    """The controller reads the true state (``sensing: oracle``): for comparison only."""

    def update(self, s: Signals, t: float) -> Measurement:
        return Measurement(t, s.x_a, s.x_v, s.v_a, s.v_v, s.current_upper, s.current_lower,
                           s.flux_upper, s.flux_lower)
