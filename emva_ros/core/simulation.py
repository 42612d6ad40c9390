"""Offline lockstep loop: plant, controller and reference without ROS.

The same objects the nodes wrap, stepped in one thread in the order the lockstep bench
uses (reference, controller, plant), so offline studies and node runs agree.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from emva_ros.core.controller import ValveController, measure
from emva_ros.core.events import EventDetector, Sample, ValveEvent
from emva_ros.core.plant import Impact, Plant
from emva_ros.core.reference import EngineReference

__all__ = ['Simulation', 'Trace', 'measure', 'sample']

TRACE_FIELDS = ('t', 'x_a', 'x_v', 'v_a', 'v_v', 'lift', 'current_upper', 'current_lower',
                'voltage_upper', 'voltage_lower', 'force_upper', 'force_lower', 'crank_deg',
                'lift_ref', 'valve_open', 'cylinder_pressure', 'energy_upper', 'energy_lower')


@dataclass
class Trace:
    """Recorded signals, one row per control period."""

    rows: list[tuple] = field(default_factory=list)
    impacts: list[Impact] = field(default_factory=list)
    events: list[ValveEvent] = field(default_factory=list)

    def array(self, name: str) -> np.ndarray:
        """One recorded signal as an array."""
        return np.array([r[TRACE_FIELDS.index(name)] for r in self.rows])


class Simulation:
    """Plant + controller + engine reference in lockstep, one control period per step."""

    def __init__(self, plant: Plant, controller: ValveController,
                 reference: EngineReference) -> None:
        self.plant, self.controller, self.reference = plant, controller, reference
        self.trace = Trace()
        self.detector = EventDetector(plant.params.mechanics.lift)

    def step(self) -> None:
        """One control period: reference, controller, plant; append a trace row."""
        pl = self.plant
        ref = self.reference.sample()
        vu, vl = self.controller.step(measure(pl), ref.valve_open)
        impacts = pl.step(vu, vl, ref.cylinder_pressure)
        self.trace.impacts.extend(impacts)
        self.reference.step(pl.period)
        s = pl.signals(cylinder_pressure=ref.cylinder_pressure)
        smp = sample(pl, s, ref.crank_deg, ref.rpm, ref.cycle, ref.valve_open, ref.lift)
        self.trace.events.extend(self.detector.update(smp, impacts))
        self.trace.rows.append((pl.t, s.x_a, s.x_v, s.v_a, s.v_v, s.lift, s.current_upper,
                                s.current_lower, *pl.applied, s.force_upper, s.force_lower,
                                ref.crank_deg, ref.lift, ref.valve_open, ref.cylinder_pressure,
                                *pl.energy))

    def run(self, duration: float) -> Trace:
        """Step for ``duration`` seconds of simulated time; close the last event."""
        for _ in range(int(round(duration / self.plant.period))):
            self.step()
        self.trace.events.extend(self.detector.flush())
        return self.trace


def sample(plant: Plant, s, crank_deg: float, rpm: float, cycle: int, valve_open: bool,
           lift_ref: float) -> Sample:
    """The event detector's sample from plant signals ``s`` and the reference's values
    (crank deg, rpm, cycle, open command, reference lift [m])."""
    y = plant.y
    return Sample(plant.t, crank_deg, rpm, cycle, valve_open, s.lift, lift_ref,
                  s.gap_upper, s.gap_lower, s.current_upper, s.current_lower,
                  sum(plant.energy), y[8] + y[9])
