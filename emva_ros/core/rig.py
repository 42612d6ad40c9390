"""The test stand around the true plant, without ROS: faults, the sensors a controller may
read and the valve-event detector, one control period per ``advance``.

The plant node and the offline loop (``simulation``) both step a ``Rig``, so a node run and
an offline study detect the same events from the same samples.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from emva_ros.core.events import EventDetector, Sample, ValveEvent
from emva_ros.core.plant import WL, WM, WU, Impact, Plant, Signals
from emva_ros.core.reference import CYCLE_DEG, ReferenceSample
from emva_ros.core.sensors import Reading, SensorModel, SensorSettings
from emva_ros.core.settings import setting, validate


@dataclass(frozen=True)
class RigSettings:
    """How the stand runs its plant (each a plant-node parameter)."""

    config: str = setting('paper.yaml', live=False,
                          doc='plant parameter file (bare names: share/emva_ros/config)')
    control_period: float = setting(1e-4, 's', 1e-5, 1e-2, live=False, doc='control period')
    start_time: float = setting(1.0, 's', 1e-3, 1e6, live=False,
                                doc='simulated time of the first period (above 0)')
    actuator_seed: int = setting(-1, '1', -1, 2**31 - 1, live=False,
                                 doc="the actuator: -1 the plant file's nominal one, else "
                                 'the instance this seed draws from its spread')
    initial_current: float = setting(0.0, 'A', 0.0, 1000.0, live=False,
                                     doc='upper-coil current of the initial closed pose (0: '
                                     "the actuator's holding current)")
    lockstep: bool = setting(True, live=False,
                             doc='advance only when the command for the period has arrived '
                             '(false: on a wall timer, from the first command on)')
    real_time_factor: float = setting(1.0, '1', 0.0, 100.0,
                                      doc='simulated / wall time; 0 = as fast as possible')
    watchdog_periods: int = setting(50, '1', 1, 1_000_000,
                                    doc='free-running: periods without a command before '
                                    'both coils are de-energized')

    def __post_init__(self) -> None:
        validate(self)


class Step(NamedTuple):
    """What one period produced: impacts in it, the true signals and the sensor reading at
    its end, the valve events that closed."""

    impacts: list[Impact]
    signals: Signals
    reading: Reading
    events: list[ValveEvent]


class Rig:
    """Steps the true plant with the reference of each period, reads its sensors and
    detects valve events."""

    def __init__(self, plant: Plant, sensors: SensorSettings = SensorSettings()) -> None:
        self.plant = plant
        self.sensors = SensorModel(sensors, plant.period)
        self.detector = EventDetector(plant.params.mechanics.lift)

    def advance(self, volts: tuple[float, float], ref: ReferenceSample | None) -> Step:
        """One period with coil voltages [V] held and the reference of its start (its
        cylinder pressure loads the valve; without one, the port pressure). Events are
        detected only with a reference (they are scored against it)."""
        p_cyl = None if ref is None else ref.cylinder_pressure
        impacts = self.plant.step(volts[0], volts[1], p_cyl)
        s = self.plant.signals(cylinder_pressure=p_cyl)
        events = [] if ref is None else self.detector.update(sample(self.plant, s, ref), impacts)
        return Step(impacts, s, self.read(s), events)

    def signals(self, ref: ReferenceSample | None) -> Signals:
        """The plant's signals now, loaded with the reference's cylinder pressure."""
        return self.plant.signals(cylinder_pressure=None if ref is None else
                                  ref.cylinder_pressure)

    def read(self, s: Signals) -> Reading:
        """What the sensors report with the plant at ``s`` (the voltages applied in the
        period that ended, the supply under its faults)."""
        f = self.plant.faults
        r = self.sensors.read(s, self.plant.applied, self.plant.supply * f.supply_scale)
        return r._replace(x_a=r.x_a + f.sensor_offset) if f.sensor_offset else r

    def close(self) -> list[ValveEvent]:
        """End of run: close the event record in progress."""
        return self.detector.flush()

    def peek(self) -> list[ValveEvent]:
        """The event record in progress as it would close now; it goes on."""
        return self.detector.peek()


def sample(plant: Plant, s: Signals, ref: ReferenceSample) -> Sample:
    """The event detector's sample from plant signals ``s`` and the reference ``ref`` read
    at the period's start: its crank angle carried on at its speed to the plant's time
    (the end of the period), so that a lift and its crank angle are of one instant."""
    y = plant.y
    crank = (ref.crank_deg + 6.0 * ref.rpm * (plant.t - ref.t)) % CYCLE_DEG
    return Sample(plant.t, crank, ref.rpm, ref.cycle, ref.valve_open, s.lift,
                  ref.lift, s.gap_upper, s.gap_lower, s.current_upper, s.current_lower,
                  sum(plant.energy), y[WU] + y[WL], y[WM], ref.open_deg, ref.close_deg,
                  ref.t, ref.crank_deg)
