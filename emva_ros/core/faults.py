"""Faults a test stand injects on purpose, and what each does to the plant (SI).

* ``supply_scale``: the driver's supply sags to ``supply_scale * V_app`` (commands are
  clipped to it).
* ``open_coil``: 'upper' or 'lower': that coil's circuit is open, its current is zero
  whatever the command (the magnet lets go).
* ``sensor_noise``, ``sensor_quantization``: the position sensor reports x + N(0, sigma)
  rounded to the quantum [m]; velocities are differentiated from the reported positions.
  The physics is untouched; the controller sees the corrupted measurement.
* ``gas_spike``: extra cylinder pressure [Pa] on the valve face until ``gas_spike_until``
  [s of simulated time] (eq 18).
* ``added_friction``: extra viscous friction on the valve stem [N s/m] (eq 17), applied
  with the valve speed at the start of each period.
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass

COILS = ('none', 'upper', 'lower')


@dataclass(frozen=True)
class Faults:
    """The faults in force; the default is a healthy bench."""

    supply_scale: float = 1.0
    open_coil: str = 'none'
    sensor_noise: float = 0.0
    sensor_quantization: float = 0.0
    gas_spike: float = 0.0
    gas_spike_until: float = -math.inf
    added_friction: float = 0.0

    def __post_init__(self) -> None:
        if self.open_coil not in COILS:
            raise ValueError(f'open_coil must be one of {list(COILS)}, got {self.open_coil!r}')
        for name in ('supply_scale', 'sensor_noise', 'sensor_quantization', 'gas_spike',
                     'added_friction'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f'{name} must be a finite number >= 0, got {v!r}')


class Sensor:
    """Position sensor with noise and quantization; velocity by differentiation."""

    def __init__(self, period: float, seed: int = 0) -> None:
        self.period, self.rng = period, random.Random(seed)
        self.last: tuple[float, float] | None = None

    def read(self, x_a: float, x_v: float, v_a: float, v_v: float,
             f: Faults) -> tuple[float, float, float, float]:
        """(x_a, x_v, v_a, v_v) as reported."""
        if f.sensor_noise == 0.0 and f.sensor_quantization == 0.0:
            self.last = None
            return x_a, x_v, v_a, v_v
        xs = []
        for x in (x_a, x_v):
            x += self.rng.gauss(0.0, f.sensor_noise) if f.sensor_noise else 0.0
            q = f.sensor_quantization
            xs.append(round(x / q) * q if q else x)
        prev, self.last = self.last, (xs[0], xs[1])
        if prev is None:
            return xs[0], xs[1], v_a, v_v
        return (xs[0], xs[1], (xs[0] - prev[0]) / self.period, (xs[1] - prev[1]) / self.period)
