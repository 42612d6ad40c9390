"""Offline lockstep loop: plant, sensors, estimator, controller and reference without ROS.

The same objects the nodes wrap, stepped in one thread in the order the lockstep bench
uses (reference, controller, plant), so offline studies and node runs agree. The plant is
the truth (its parameters may be an instance drawn from the design's spread); the
controller acts on its estimate of the state: from the sensors (``sensing='sensors'``,
through an ``Observer`` of its own model) or, for comparison, the true state
(``sensing='oracle'``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from emva_ros.core.actuator import describe
from emva_ros.core.controller import ControllerSettings, Measurement, ValveController, measure
from emva_ros.core.events import ValveEvent
from emva_ros.core.flight import Flight
from emva_ros.core.observer import SENSING, Observer, ObserverSettings, OracleEstimator
from emva_ros.core.params import PlantParams
from emva_ros.core.plant import Impact, Plant
from emva_ros.core.reference import (CYCLE_DEG, START_CRANK_DEG, EngineReference,
                                     EngineSettings, for_actuator)
from emva_ros.core.rig import Rig, Step
from emva_ros.core.sensors import SensorSettings

__all__ = ['Simulation', 'Trace', 'bench', 'measure']

TRACE_FIELDS = ('t', 'x_a', 'x_v', 'v_a', 'v_v', 'lift', 'current_upper', 'current_lower',
                'voltage_upper', 'voltage_lower', 'force_upper', 'force_lower', 'crank_deg',
                'lift_ref', 'valve_open', 'cylinder_pressure', 'energy_upper', 'energy_lower',
                'sensed_x_a', 'estimated_x_a', 'estimated_v_a')


@dataclass
class Trace:
    """Recorded signals, one row per control period: the plant and the engine reference
    at the period's end (``t``); ``sensed_x_a``, ``estimated_x_a``, ``estimated_v_a``
    what the controller read at its start and acted on over it."""

    rows: list[tuple] = field(default_factory=list)
    impacts: list[Impact] = field(default_factory=list)
    events: list[ValveEvent] = field(default_factory=list)
    flights: list[tuple[str, Flight]] = field(default_factory=list)  # (law, flight) ended

    def array(self, name: str) -> np.ndarray:
        """One recorded signal as an array."""
        return np.array([r[TRACE_FIELDS.index(name)] for r in self.rows])


class Simulation:
    """Plant + sensors + estimator + controller + engine reference in lockstep."""

    def __init__(self, plant: Plant, controller: ValveController,
                 reference: EngineReference, sensing: str = 'sensors',
                 sensors: SensorSettings = SensorSettings(),
                 observer: ObserverSettings = ObserverSettings()) -> None:
        if sensing not in SENSING:
            raise ValueError(f'sensing: {sensing!r} is not one of {list(SENSING)}')
        self.plant, self.controller, self.reference = plant, controller, reference
        self.sensing = sensing
        self.trace = Trace()
        self._provisional: list[ValveEvent] = []  # run's peek at the record in progress
        self.rig = Rig(plant, sensors)
        self.oracle = OracleEstimator()
        self.observer = Observer(controller.p, plant.period, sensors, observer)
        hold = controller.settings.hold_current
        pose = controller.phase if controller.phase in ('closed', 'open') else 'closed'
        self.observer.reset(pose, hold if pose == 'closed' else 0.0,
                            hold if pose == 'open' else 0.0, plant.t)
        s = plant.signals()
        self.last = Step([], s, self.rig.read(s), [])

    def estimate(self) -> Measurement:
        """What the controller acts on at the present period."""
        last, t = self.last, self.plant.t
        if self.sensing == 'oracle':
            return self.oracle.update(last.signals, t)
        return self.observer.update(last.reading, t)

    def step(self) -> None:
        """One control period: reference, controller, plant; append a trace row."""
        self._take_back()
        pl = self.plant
        ref = self.reference.sample()
        m = self.estimate()
        volts = self.controller.step(m, ref.valve_open, ref)
        self.trace.flights.extend(self.controller.finished)
        self.controller.finished.clear()
        sensed = self.last.reading.x_a
        self.last = step = self.rig.advance(volts, ref)
        s = step.signals
        self.trace.impacts.extend(step.impacts)
        now = self.reference.step(pl.period)  # the reference at the row's instant
        self.trace.events.extend(step.events)
        self.trace.rows.append((pl.t, s.x_a, s.x_v, s.v_a, s.v_v, s.lift, s.current_upper,
                                s.current_lower, *pl.applied, s.force_upper, s.force_lower,
                                now.crank_deg, now.lift, now.valve_open, now.cylinder_pressure,
                                *pl.energy, sensed, m.x_a, m.v_a))

    def _take_back(self) -> None:
        """Drop the last run's provisional close of the record in progress."""
        if self._provisional:
            del self.trace.events[-len(self._provisional):]
            self._provisional = []

    def run(self, duration: float) -> Trace:
        """Step for ``duration`` seconds of simulated time; the trace's events end with
        the record in progress as it would close now (``Rig.peek``). It is provisional: a
        later ``step`` takes it back and goes on with the record, so a run split in parts
        scores what one run would (closed for good, a flight in progress at a part's end
        was a failed catch)."""
        for _ in range(int(round(duration / self.plant.period))):
            self.step()
        self._take_back()
        self._provisional = self.rig.peek()
        self.trace.events.extend(self._provisional)
        return self.trace


def bench(plant: PlantParams, law: str = 'pid', engine: EngineSettings = EngineSettings(),
          model: PlantParams | None = None, settings: ControllerSettings = ControllerSettings(),
          sensing: str = 'sensors', sensors: SensorSettings = SensorSettings(),
          observer: ObserverSettings = ObserverSettings(), period: float = 1e-4,
          t0: float = 1e-3) -> Simulation:
    """The offline bench as the nodes assemble it: the true ``plant`` (an instance of the
    design, perhaps drawn from its spread) started closed and held; a controller of flight
    law ``law`` on ``model`` (default: the plant itself, i.e. the nominal design when the
    plant is nominal), acting through ``sensing``; the engine reference with the timing
    and transition of the model's actuator."""
    model = model or plant
    ctl = ValveController(model, settings, law=law, period=period)
    pl = Plant(plant, period)
    pl.reset('closed', current_upper=ctl.settings.hold_current, t0=t0)
    ref = EngineReference(for_actuator(engine, describe(model)), START_CRANK_DEG, t0=t0)
    return Simulation(pl, ctl, ref, sensing, sensors, observer)


def cycles_duration(cycles: float, rpm: float) -> float:
    """Simulated time [s] of ``cycles`` four-stroke cycles at ``rpm``."""
    return cycles * CYCLE_DEG / (6.0 * rpm)
