"""reference: crank speed and angle, valve timing, lift profile and cylinder pressure.

Publishes emva/reference, a trajectory_msgs/JointTrajectory sampled every
``sample_period`` from ``core.reference.EngineReference``, on each /clock tick: the points
from that instant to ``horizon`` beyond it (as a JointTrajectoryController receives its
targets). The controller and the plant sample it at each state's stamp, so the control
loop itself has two hops per period (plant -> controller -> plant) and the reference one
message per clock tick. Speed, timing and profile are live parameters (``rpm`` with
``rpm_ramp``, ``open_deg``, ``close_deg``, ``profile``, ...); a change shows in the points
computed after it (at most ``horizon`` later in simulated time).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import fields, replace
from typing import Any

from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory

from emva_ros import topics
from emva_ros.cdr import JointTrajectoryEncoder, leading_time_ns
from emva_ros.core.params import load_plant_params
from emva_ros.core.reference import (PROFILES, EngineReference, EngineSettings,
                                    ReferenceSample)
from emva_ros.nodes.common import LOOP_QOS, Param, ParamNode, run, seconds_to_ns

_D = EngineSettings()
LIVE = (
    Param('rpm', _D.rpm, 'target crank speed', 'rpm', 100.0, 12000.0),
    Param('rpm_ramp', _D.rpm_ramp, 'crank acceleration toward rpm (0: jump)', 'rpm/s',
          0.0, 1e6),
    Param('open_deg', _D.open_deg, 'valve opening command', 'crank deg', 0.0, 720.0),
    Param('close_deg', _D.close_deg, 'valve closing command', 'crank deg', 0.0, 720.0),
    Param('profile', _D.profile, 'lift reference profile', choices=PROFILES),
    Param('transition_time', _D.transition_time, 'duration of a bi-positional transition',
          's', 1e-4, 0.1),
    Param('smooth_ramp_deg', _D.smooth_ramp_deg, 'ramp of the smooth (Fig 8) profile',
          'crank deg', 1.0, 360.0),
    Param('intake_pressure', _D.intake_pressure, 'manifold pressure', 'Pa', 1e3, 1e7),
    Param('exhaust_pressure', _D.exhaust_pressure, 'exhaust back-pressure', 'Pa', 1e3, 1e7),
    Param('compression_ratio', _D.compression_ratio, 'compression ratio', '1', 2.0, 30.0),
    Param('polytropic_index', _D.polytropic_index, 'polytropic index', '1', 1.0, 1.67),
    Param('peak_pressure', _D.peak_pressure, 'firing peak pressure', 'Pa', 1e4, 3e7),
)


class ReferenceNode(ParamNode):
    """Publishes the engine reference over the coming ``horizon`` at each /clock tick."""

    PARAMS = (Param('config', 'paper.yaml', 'plant parameter file (for the lift)',
                    read_only=True),
              Param('start_crank_deg', 0.0, 'crank angle at the first period', 'crank deg',
                    0.0, 720.0, read_only=True),
              Param('sample_period', 1e-4, 'time between trajectory points (the plant\'s '
                    'control_period)', 's', 1e-5, 1e-2, read_only=True),
              Param('horizon', 1e-3, 'how far each trajectory reaches beyond its /clock '
                    'tick (if shorter than the plant\'s clock_period, the plant ticks early '
                    'when a trajectory runs out)', 's', 1e-5, 1.0)) + LIVE

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('reference', **kwargs)
        lift = load_plant_params(self.value('config')).mechanics.lift
        names = {f.name for f in fields(EngineSettings)}
        self.settings = EngineSettings(lift=lift, **{p.name: self.value(p.name) for p in LIVE
                                                     if p.name in names})
        self.engine: EngineReference | None = None
        self.samples: deque[tuple[int, ReferenceSample]] = deque()  # computed, from the present on
        self.period_ns = seconds_to_ns(self.value('sample_period'))
        self.encoder = JointTrajectoryEncoder(topics.REFERENCE_NAMES)
        self.pub = self.publisher(JointTrajectory, topics.REFERENCE, LOOP_QOS)
        # only the tick's time is needed: read it from the serialized Clock
        self.create_subscription(Clock, topics.CLOCK,
                                 lambda data: self.on_clock(leading_time_ns(data)), LOOP_QOS,
                                 raw=True)

    def on_params(self, changes: dict[str, Any]) -> None:
        live = {k: v for k, v in changes.items() if k in {p.name for p in LIVE}}
        if not live:
            return
        if self.engine is not None:
            self.engine.update(**live)
            self.settings = self.engine.settings
        else:
            self.settings = replace(self.settings, **live)

    def on_clock(self, ns: int) -> None:
        """A /clock tick at ``ns`` (the plant's present): publish the reference from the
        newest sample at or before it to ``horizon`` beyond it."""
        if self.engine is None:
            self.engine = EngineReference(self.settings, self.value('start_crank_deg'),
                                          ns * 1e-9)
            self.samples.append((ns, self.engine.sample()))
        samples = self.samples
        reach = ns + seconds_to_ns(self.value('horizon'))
        while samples[-1][0] < reach:
            samples.append((samples[-1][0] + self.period_ns,
                            self.engine.step(self.period_ns * 1e-9)))
        while len(samples) > 1 and samples[1][0] <= ns:
            samples.popleft()
        self.pub.publish(self.encode(samples))

    def encode(self, samples: deque[tuple[int, ReferenceSample]]) -> bytes:
        """The trajectory of ``samples`` (stamped at the first; SI: rad, m, Pa, rad/s)."""
        t0 = samples[0][0]
        return self.encoder.encode(t0, [
            (t - t0, (math.radians(s.crank_deg), s.lift, s.cylinder_pressure,
                      1.0 if s.valve_open else 0.0, float(s.cycle)),
             (s.rpm * math.pi / 30.0, s.lift_rate, 0.0, 0.0, 0.0)) for t, s in samples])


def main(args: list[str] | None = None) -> int:
    return run(ReferenceNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
