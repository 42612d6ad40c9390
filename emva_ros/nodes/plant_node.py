"""plant: the EMVA simulator node and the bench's time authority (/clock).

Lockstep: at each control period t_k the plant publishes emva/state stamped t_k (and /clock
every ``clock_period``), then waits for emva/command stamped t_k (and, when a reference
publisher exists, for an emva/reference trajectory that covers t_k) before it advances.
Free-running: a wall timer advances one period at a time and the latest command acts when
it arrives; time starts with the first command (until then the plant holds its initial
state and re-sends it, as in lockstep, so a controller that starts late finds the valve
where the run begins, not dropped from a coil left without current). The real-time
factor paces simulated time against wall time (0: as fast as possible, lockstep only).

The node is an adapter: the plant, its sensor and the event detection are a core
``Rig``; the gate and the pacing are ``core.lockstep``. The bench drives it through
``stop_at_cycle``, ``pause``, ``announce``, ``close``, ``event_hooks`` and ``counters``.
"""
from __future__ import annotations

import math
import struct
import time
from typing import Any, Callable

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String, UInt8MultiArray

from emva_ros.core.actuator import describe
from emva_ros.core.events import ValveEvent
from emva_ros.core.faults import Faults
from emva_ros.core.lockstep import LockstepGate, Pacer
from emva_ros.core.params import to_dict
from emva_ros.core.plant import Plant, Signals
from emva_ros.core.reference import ReferenceSample
from emva_ros.core.rig import Rig, RigSettings
from emva_ros.core.sensors import SensorModel, SensorSettings
from emva_ros.core.settings import Spec, from_values, refusal, specs
from emva_ros.core.spread import load_design
from emva_ros.nodes.common import (BATCH_QOS, EVENT_QOS, LATCHED_QOS, LOOP_QOS,
                                   CountingPublisher, ParamNode, PublisherPresence, json_msg,
                                   run, seconds_to_ns, set_stamp, wall_timer)
from emva_ros.wire import schema
from emva_ros.wire.batch import BatchEncoder
from emva_ros.wire.cdr import Float64ArrayEncoder, Joints, JointStateEncoder, leading_time_ns

# each per-period topic's number in emva/batch
STATE_I, SENSORS_I, FORCES_I, COMMAND_I = (schema.BATCHED.index(t) for t in (
    schema.STATE, schema.SENSORS, schema.FORCES, schema.COMMAND))

NODE_SPECS = (
    Spec('publish_forces', True, doc='publish emva/forces every period'),
    Spec('clock_period', 1e-3, 's', 0.0, 1.0,
         doc="simulated time between /clock messages (0: every control period); the states "
         "carry every period's stamp"),
    Spec('resend_period', 0.2, 's', 0.01, 10.0,
         doc='wall time after which a waiting plant re-sends its state (start-up, lost '
         'messages)'),
)


class PlantNode(ParamNode):
    """Wraps a core ``Rig``; publishes clock, state, forces, contacts, valve events."""

    SPECS = specs(RigSettings) + NODE_SPECS + specs(Faults) + specs(SensorSettings)

    def __init__(self, publish_now: bool = True, **kwargs: Any) -> None:
        """``publish_now=False``: the first period waits for ``announce()`` (the bench, so
        that a logger in another process sees every message the counts say)."""
        super().__init__('plant', **kwargs)
        self.settings = from_values(RigSettings, self._values)
        rs = self.settings
        self.design = load_design(rs.config)
        params = self.design.instance(rs.actuator_seed)
        self.actuator = describe(params)
        plant = Plant(params, rs.control_period)
        plant.reset('closed', current_upper=rs.initial_current or self.actuator.hold_current,
                    t0=rs.start_time)
        self.rig = Rig(plant, from_values(SensorSettings, self._values))
        self.plant = plant
        plant.faults = self.faults_from(self._values, {})
        self.gate: LockstepGate[ReferenceSample] = LockstepGate(
            seconds_to_ns(rs.start_time), seconds_to_ns(rs.control_period))
        self.pacer = Pacer(rs.real_time_factor)
        self.has_reference = PublisherPresence(self, schema.REFERENCE)
        self.reference: ReferenceSample | None = None  # the one of the period being stepped
        self.since_command = 0
        self.watchdog_tripped = False
        self.commanded = False  # free-running: time starts with the first command
        self.last_volts = (0.0, 0.0)
        self.paused = False  # the bench stops stepping to drain in-flight messages
        self._stop_cycle: int | None = None  # pause after this many engine cycles
        self._first_cycle: float | None = None  # engine cycle of the first reference
        self._done = Future()
        self.resends = 0
        self.rejected_commands = 0
        self._stale_unreported, self._stale_reported_at = 0, -math.inf
        self._several_controllers = False
        self.event_count = 0
        # called with each closed valve event (the bench logs them; the node keeps none)
        self.event_hooks: list[Callable[[dict], None]] = []
        self.pub_clock = self.publisher(Clock, schema.CLOCK, LOOP_QOS)
        # per-period topics: sent while subscribed, and gathered into emva/batch while a
        # logger takes batches (wire.batch): the logger then costs the loop one delivery
        # per clock_period instead of four per period
        self.live: dict[str, CountingPublisher] = {}
        self.subscribed: dict[str, bool] = {}
        self.pub_state = self.loop_publisher(JointState, schema.STATE)
        self.pub_sensors = self.loop_publisher(JointState, schema.SENSORS)
        self.pub_forces = self.loop_publisher(Float64MultiArray, schema.FORCES)
        self.pub_batch = self.loop_publisher(UInt8MultiArray, schema.BATCH, BATCH_QOS)
        self.batch = BatchEncoder([self.resolve_topic_name(t) for t in schema.BATCHED])
        self.pub_contacts = self.publisher(JointState, schema.CONTACTS, EVENT_QOS)
        self.pub_events = self.publisher(String, schema.VALVE_EVENTS, EVENT_QOS)
        self.pub_faults = self.publisher(String, schema.FAULTS, EVENT_QOS)
        self.pub_info = self.publisher(String, schema.PLANT_INFO, LATCHED_QOS)
        self.pub_info.publish(json_msg(self.info()))
        self.joint_state_subscription(schema.COMMAND, self.on_command, LOOP_QOS,
                                      tap=self.batch_command)
        self.reference_subscription(self.gate.track, self.has_reference, self.on_reference)
        self._last_publish = time.monotonic()
        self._next_clock_ns = 0
        self._state = JointStateEncoder(schema.STATE_LAYOUT.joints)
        self._sensors = JointStateEncoder(schema.SENSORS_LAYOUT.joints)
        self._reading = self.rig.read(plant.signals())
        self._forces = Float64ArrayEncoder(schema.FORCES_LAYOUT.dim_label,
                                          len(schema.FORCES_LAYOUT.labels))
        wall_timer(self, 0.5, self.check_graph)
        if rs.lockstep:
            wall_timer(self, self.value('resend_period'), self.resend)
        else:
            wall_timer(self, plant.period / (rs.real_time_factor or 1.0), self.free_run)
        if publish_now:
            self.publish()

    def info(self) -> dict[str, Any]:
        """What the plant tells its controller and reference (emva/plant_info): its period
        and supply, the sensors' specification, and the actuator instance it simulates
        (the truth: a controller reads it only as its explicit ``model: oracle``)."""
        p = self.plant.params
        return {'control_period': self.plant.period, 'start_time': self.settings.start_time,
                'supply_voltage': self.plant.supply, 'config': self.design.source,
                'lift': p.mechanics.lift, 'stroke': p.stroke,
                'seat_position': p.seat_position,
                'sensors': self.rig.sensors.s.__dict__,
                'actuator_seed': self.settings.actuator_seed, 'actuator': to_dict(p),
                'actuator_figures': self.actuator.as_dict()}

    # -- the bench's interface ------------------------------------------------------------
    def stop_at_cycle(self, cycle: int) -> Future:
        """Pause once the reference has run ``cycle`` engine cycles from where it started;
        the future then holds the simulated time [s]."""
        self._stop_cycle = cycle
        return self._done

    def pause(self) -> None:
        """Stop stepping (in-flight messages can then drain)."""
        self.paused = True
        self.flush_batch()

    def counters(self) -> dict[str, int]:
        """Steps taken, commands refused (stale stamp, non-finite), repeats ignored (an
        answer to a re-sent state), state re-sends."""
        return {'control_steps': self.gate.steps, 'stale_commands': self.gate.stale,
                'repeat_commands': self.gate.repeats,
                'rejected_commands': self.rejected_commands, 'resends': self.resends}

    def engine_cycle(self) -> float:
        """Engine cycles the reference has run by the present period (from its first
        sample: the reference may start anywhere in a cycle)."""
        ref = self.reference
        if ref is None:
            return 0.0
        now = ref.cycle + ref.crank_deg / 720.0
        if self._first_cycle is None:
            self._first_cycle = now
        return now - self._first_cycle

    @property
    def sim_time(self) -> float:
        """Simulated time of the plant [s]."""
        return self.plant.t

    # -- inputs -------------------------------------------------------------------------
    def on_command(self, msg: Joints) -> None:
        volts = self.checked_volts(msg)
        if volts is None:
            return
        if not self.settings.lockstep:
            self.last_volts = volts
            self.since_command = 0
            self.commanded = True
            if self.watchdog_tripped:
                self.watchdog_tripped = False
                self.fault('watchdog_recovered', 'commands are arriving again')
            return
        stale = self.gate.stale
        if not self.gate.offer(msg.stamp_ns, volts):
            if self.gate.stale > stale:  # not a repeat for the period just stepped
                self.refuse_stale(msg.stamp_ns)
            return
        self.try_step()

    def refuse_stale(self, stamp_ns: int) -> None:
        """A command for another period than t_k: refused and counted. A repeat of the
        previous period's (the answer to a re-sent state) is expected; any other is a
        contract violation, reported on /emva/faults (at most once a second, with the
        count since the last report)."""
        self.get_logger().warning(
            f'command for t={stamp_ns * 1e-9:.6f} s refused: the plant waits for '
            f't={self.plant.t:.6f} s', throttle_duration_sec=1.0)
        if stamp_ns == self.gate.now_ns - self.gate.period_ns:
            return
        self._stale_unreported += 1
        now = time.monotonic()
        if now - self._stale_reported_at >= 1.0:
            self.fault('command_stale', f'{self._stale_unreported} command(s) stamped other '
                       f'than t_k refused (latest for t={stamp_ns * 1e-9:.6f} s, the plant '
                       f'waits for t={self.plant.t:.6f} s)')
            self._stale_reported_at, self._stale_unreported = now, 0

    def check_graph(self) -> None:
        """Who subscribes to the per-period topics (a matched event may tell sooner), and
        whether more than one controller publishes commands."""
        for name, pub in self.live.items():
            self.subscribed[name] = pub.pub.get_subscription_count() > 0
        self.check_controllers()

    def check_controllers(self) -> None:
        """More than one publisher on emva/command breaks the contract (two controllers
        answer each period): reported on /emva/faults when it begins and when it ends."""
        n = self.count_publishers(schema.COMMAND)
        if (n > 1) != self._several_controllers:
            self._several_controllers = n > 1
            self.fault('several_controllers' if n > 1 else 'one_controller',
                       f'{n} publishers on {schema.COMMAND}' + (
                           ': each period takes the first command stamped t_k'
                           if n > 1 else ''))

    def on_reference(self) -> None:
        if self.settings.lockstep:
            self.try_step()

    # -- faults -------------------------------------------------------------------------
    def faults_from(self, values: dict[str, Any], changes: dict[str, Any]) -> Faults:
        """Faults from the fault.* parameters; a spike's end counts from a set of it."""
        faults = from_values(Faults, values)
        until = self.plant.faults.gas_spike_until
        if 'fault.gas_spike' in changes or 'fault.gas_spike_duration' in changes:
            d = faults.gas_spike_duration
            until = self.plant.t + d if d > 0 else -math.inf
        return from_values(Faults, values, gas_spike_until=until)

    def validate(self, values: dict[str, Any]) -> str | None:
        return refusal(Faults, values) or refusal(SensorSettings, values)

    def apply(self, changes: dict[str, Any]) -> None:
        if 'real_time_factor' in changes:
            self.pacer.factor = changes['real_time_factor']
        if any(k.startswith('sensor.') for k in changes):
            self.rig.sensors = SensorModel(from_values(SensorSettings, self._values),
                                           self.plant.period)
        if any(k.startswith(('fault.', 'sensor.')) for k in changes):
            self.plant.faults = self.faults_from(self._values, changes)
            self.fault('fault_injected', ', '.join(f'{k}={v}' for k, v in changes.items()))

    def checked_volts(self, msg: Joints) -> tuple[float, float] | None:
        """Command voltages, or None (rejected). Non-finite: rejected and counted;
        beyond the supply: clamped. Both publish a fault event."""
        try:
            cmd = schema.COMMAND_LAYOUT.unpack(msg)
        except ValueError as exc:
            self.fault('command_malformed', str(exc))
            return None
        volts = (float(cmd.voltage_upper), float(cmd.voltage_lower))
        vs = self.plant.supply
        if -vs <= volts[0] <= vs and -vs <= volts[1] <= vs:
            return volts  # the usual case (NaN fails these comparisons)
        if not all(math.isfinite(v) for v in volts):
            self.rejected_commands += 1
            self.fault('command_non_finite', f'voltages {volts} rejected')
            return None
        self.fault('command_clamped', f'voltages {volts} clamped to +-{vs} V')
        return (min(max(volts[0], -vs), vs), min(max(volts[1], -vs), vs))

    def fault(self, kind: str, detail: str) -> None:
        """Publish and log a fault event (after the batch so far: a logger logs it at
        the stamp of the newest state, as with per-period delivery)."""
        self.flush_batch()
        self.pub_faults.publish(json_msg({'t': self.plant.t, 'kind': kind, 'detail': detail}))
        self.get_logger().warning(f'{kind}: {detail}', throttle_duration_sec=1.0)

    # -- stepping -----------------------------------------------------------------------
    def try_step(self) -> None:
        """Lockstep: step once the command of t_k (and its reference, if any) is in."""
        if self.paused:
            return
        ready = self.gate.take(self.has_reference())
        if ready is None:
            return
        volts, ref = ready
        self.reference = ref if ref is not None else self.reference
        self.advance(volts)

    def free_run(self) -> None:
        if self.paused:
            return
        if not self.commanded:  # the stand starts when its controller first answers
            self.resend()
            return
        self.since_command += 1
        if self.since_command > self.settings.watchdog_periods and not self.watchdog_tripped:
            self.watchdog_tripped = True
            vs = self.plant.supply
            self.last_volts = (-vs, -vs)  # drive both currents to zero, then nothing
            self.fault('watchdog', f'no command for {self.settings.watchdog_periods} '
                       'periods: both coils de-energized')
        self.reference = self.gate.track.at(self.gate.now_ns) or self.reference  # else hold
        self.gate.steps += 1
        self.advance(self.last_volts)

    def advance(self, volts: tuple[float, float]) -> None:
        """Step the rig one period (the gate has counted it); publish what it produced."""
        self.pacer.start(self.plant.t)
        ref = self.reference
        impacts, s, self._reading, events = self.rig.advance(volts, ref)
        for imp in impacts:
            name, velocity = schema.contact_arrays(imp)
            msg = JointState(name=name, velocity=velocity)
            set_stamp(msg.header.stamp, seconds_to_ns(imp.time))
            self.pub_contacts.publish(msg)
        for ev in events:
            self.publish_event(ev)
        if ref is not None and self._stop_cycle is not None and \
                self.engine_cycle() >= self._stop_cycle:
            self.paused = True
            if not self._done.done():
                self._done.set_result(self.plant.t)
        if self.settings.lockstep:
            self.pacer.pace(self.plant.t)
        self.publish(s)

    def publish_event(self, ev: ValveEvent) -> None:
        """Hand a closed valve event to the hooks and publish it (if the context runs)."""
        payload = ev.as_dict()
        self.event_count += 1
        for hook in self.event_hooks:
            hook(payload)
        if self.context.ok():
            self.flush_batch()  # first: it is logged at the newest state's stamp
            self.pub_events.publish(json_msg(payload))

    # -- per-period topics and their batch ------------------------------------------------
    def loop_publisher(self, msg_type: type, topic: str, qos=LOOP_QOS) -> CountingPublisher:
        """A per-period publisher that sends only while it has subscribers (until the
        first graph check it assumes some; a matched event turns it on at once)."""
        name = self.resolve_topic_name(topic)

        def matched(info) -> None:
            self.subscribed[name] = info.current_count > 0
        pub = self.publisher(msg_type, topic, qos,
                             event_callbacks=PublisherEventCallbacks(matched=matched))
        self.live[name], self.subscribed[name] = pub, True
        return pub

    def emit(self, pub: CountingPublisher, index: int, stamp_ns: int, data: bytes) -> None:
        """A serialized per-period message of t_k (``index`` in schema.BATCHED): to its
        subscribers, and into the batch while a logger takes batches; counted once."""
        live, batching = self.subscribed[pub.name], self.subscribed[self.pub_batch.name]
        if live:
            pub.pub.publish(data)
        if batching:
            self.batch.add(index, stamp_ns, data)
        if live or batching:
            self.sent[pub.name] += 1

    def batch_command(self, data: bytes) -> None:
        """Every command received goes into the batch as it came (a logger taking batches
        does not subscribe to emva/command), logged at its stamp."""
        if self.subscribed[self.pub_batch.name]:
            try:
                stamp = leading_time_ns(data)
            except (IndexError, struct.error):  # too short: logged at t_k as received
                stamp = self.gate.now_ns
            self.batch.add(COMMAND_I, stamp, data)
            if self.paused:
                self.flush_batch()

    def announce(self) -> None:
        """Send the first period of a plant made with ``publish_now=False`` (the bench,
        once a logger in another process has matched: nothing went out before it, so the
        bag holds exactly what the counts say)."""
        self.publish()

    def flush_batch(self) -> None:
        """Publish the batch gathered so far (each clock tick, on pause, re-send, close)."""
        if len(self.batch):
            self.pub_batch.publish(self.batch.take())

    def publish(self, s: Signals | None = None, resend: bool = False) -> None:
        """Publish /clock (when due, re-sending or out of reference; the batch gathered
        until then first), the state and (optionally) the forces of t_k."""
        ns = self.gate.now_ns
        # first period at or after each clock_period; re-sends; and whenever the reference
        # trajectory ends before t_k (a horizon shorter than clock_period): the tick is what
        # makes the reference publish, so the loop never waits for a re-send
        if ns >= self._next_clock_ns or resend or self.gate.track.ends_before(ns):
            self.flush_batch()
            clock = Clock()
            set_stamp(clock.clock, ns)
            self.pub_clock.publish(clock)
            period = seconds_to_ns(self.value('clock_period'))
            self._next_clock_ns = (ns // period + 1) * period if period > 0 else ns + 1
        if s is None:
            s = self.rig.signals(self.reference)
        record = schema.state_record(s, self.plant.applied)
        self.emit(self.pub_state, STATE_I, ns,
                  self._state.encode(ns, *schema.STATE_LAYOUT.pack(record)))
        sensed = schema.sensors_record(self._reading)
        self.emit(self.pub_sensors, SENSORS_I, ns,
                  self._sensors.encode(ns, *schema.SENSORS_LAYOUT.pack(sensed)))
        if self.value('publish_forces'):  # no header: logged at its state's stamp
            self.emit(self.pub_forces, FORCES_I, ns,
                      self._forces.encode(schema.FORCES_LAYOUT.pack(s)))
        if self.paused:
            self.flush_batch()
        self._last_publish = time.monotonic()

    def resend(self) -> None:
        """Nothing arrived for a while (lockstep: start-up, lost message; free-running:
        before the first command): re-send t_k."""
        if not self.paused and time.monotonic() - self._last_publish >= self.value('resend_period'):
            self.resends += 1
            self.publish(resend=True)

    def close(self) -> None:
        """Close the valve-event record in progress (end of run); send the last batch."""
        for ev in self.rig.close():
            self.publish_event(ev)
        if self.context.ok():
            self.flush_batch()


def main(args: list[str] | None = None) -> int:
    return run(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
