"""reference: crank speed and angle, valve timing, lift profile and cylinder pressure.

Publishes emva/reference once per plant period from ``core.reference.EngineReference``,
one period ahead: the state of t_k triggers the reference of t_k+1 (the reference depends
on time only), so it waits at the controller and the plant before their state arrives and
the loop has two hops per period (plant -> controller -> plant), not three. The first
state is answered for its own instant too. Speed, timing and profile are live
parameters (``rpm`` with ``rpm_ramp``, ``open_deg``, ``close_deg``, ``profile``, ...).
"""
from __future__ import annotations

import math
from dataclasses import fields, replace
from typing import Any

from sensor_msgs.msg import JointState

from emva_ros import topics
from emva_ros.cdr import JointStateEncoder, leading_time_ns
from emva_ros.core.params import load_plant_params
from emva_ros.core.reference import PROFILES, EngineReference, EngineSettings
from emva_ros.nodes.common import LOOP_QOS, Param, ParamNode, StampedInbox, run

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
    """Answers the plant state of t_k with the engine reference of t_k+1 (see above)."""

    PARAMS = (Param('config', 'paper.yaml', 'plant parameter file (for the lift)',
                    read_only=True),
              Param('start_crank_deg', 0.0, 'crank angle at the first period', 'crank deg',
                    0.0, 720.0, read_only=True)) + LIVE

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('reference', **kwargs)
        lift = load_plant_params(self.value('config')).mechanics.lift
        names = {f.name for f in fields(EngineSettings)}
        settings = EngineSettings(lift=lift, **{p.name: self.value(p.name) for p in LIVE
                                                if p.name in names})
        self.engine: EngineReference | None = None
        self.settings = settings
        self.last_ns: int | None = None  # stamp of the newest reference sent
        self.state_ns: int | None = None  # stamp of the newest state answered
        self.outbox = StampedInbox(depth=2)  # the last two references sent, by stamp
        self.encoder = JointStateEncoder(topics.REFERENCE_NAMES)
        self.pub = self.publisher(JointState, topics.REFERENCE, LOOP_QOS)
        # only the state's stamp is needed: read it from the serialized message
        self.create_subscription(JointState, topics.STATE,
                                 lambda data: self.on_state(leading_time_ns(data)), LOOP_QOS,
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

    def on_state(self, ns: int) -> None:
        """The plant published its state of t_k = ``ns``."""
        if self.engine is None:
            self.engine = EngineReference(self.settings, self.value('start_crank_deg'),
                                          ns * 1e-9)
            self.send(ns, self.engine.sample())
        elif ns == self.state_ns:  # the plant re-sent t_k: send t_k and t_k+1 again
            for stamp in sorted(self.outbox.items):
                self.pub.publish(self.outbox.get(stamp))
            return
        elif ns > self.last_ns:  # no look-ahead for t_k yet (first periods, a gap)
            self.send(ns, self.engine.step((ns - self.last_ns) * 1e-9))
        elif ns < self.last_ns:
            return  # older than what was sent: nothing to do
        if self.state_ns is not None and ns > self.state_ns:
            ahead = ns + (ns - self.state_ns)  # one plant period on
            self.send(ahead, self.engine.step((ahead - self.last_ns) * 1e-9))
        self.state_ns = ns

    def send(self, ns: int, sample) -> None:
        """Publish the reference of instant ``ns`` (keeps the last two for re-sends)."""
        m = self.encoder.encode(
            ns, (math.radians(sample.crank_deg), sample.lift, sample.cylinder_pressure,
                 1.0 if sample.valve_open else 0.0, float(sample.cycle)),
            (sample.rpm * math.pi / 30.0, sample.lift_rate, 0.0, 0.0, 0.0))
        self.outbox.put(ns, m)
        self.last_ns = ns
        self.pub.publish(m)


def main(args: list[str] | None = None) -> int:
    return run(ReferenceNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
