"""plant: the EMVA simulator node and the bench's time authority (/clock).

Lockstep: at each control period t_k the plant publishes emva/state stamped t_k (and /clock
every ``clock_period``), then waits for emva/command stamped t_k (and, when a reference
publisher exists, for an emva/reference trajectory that covers t_k) before it advances.
Free-running: a wall timer advances one period at a time and the latest command acts when
it arrives. The real-time factor paces simulated time against wall time (0: as fast as
possible, lockstep only).
"""
from __future__ import annotations

import math
import time
from typing import Any

from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from emva_ros import topics
from emva_ros.cdr import Float64ArrayEncoder, Joints, JointStateEncoder
from emva_ros.core.controller import ControllerSettings
from emva_ros.core.events import EventDetector
from emva_ros.core.faults import Faults, Sensor
from emva_ros.core.params import load_plant_params
from emva_ros.core.plant import Plant, Signals
from emva_ros.core.simulation import sample
from emva_ros.nodes.common import (EVENT_QOS, LOOP_QOS, Param, ParamNode, PublisherPresence,
                                   ReferenceTrack, json_msg, run, seconds_to_ns, set_stamp,
                                   wall_timer)


class PlantNode(ParamNode):
    """Wraps ``core.plant.Plant``; publishes clock, state, forces, contacts, valve events."""

    PARAMS = (
        Param('config', 'paper.yaml', 'plant parameter file (bare names: share/emva_ros/config)',
              read_only=True),
        Param('control_period', 1e-4, 'control period', 's', 1e-5, 1e-2, read_only=True),
        Param('real_time_factor', 1.0, 'simulated / wall time; 0 = as fast as possible',
              '1', 0.0, 100.0),
        Param('lockstep', True, 'advance only when the command for the period has arrived',
              read_only=True),
        Param('start_time', 1.0, 'simulated time of the first period (above 0)', 's',
              1e-3, 1e6, read_only=True),
        Param('initial_current', ControllerSettings().hold_current,
              'upper-coil current of the initial closed pose', 'A', 0.0, 100.0,
              read_only=True),
        Param('publish_forces', True, 'publish emva/forces every period'),
        Param('clock_period', 1e-3, 'simulated time between /clock messages (0: every '
              'control period); the states carry every period\'s stamp', 's', 0.0, 1.0),
        Param('resend_period', 0.2, 'wall time after which a waiting plant re-sends its '
              'state (start-up, lost messages)', 's', 0.01, 10.0),
        Param('watchdog_periods', 50, 'free-running: periods without a command before both '
              'coils are de-energized', '1', 1, 1_000_000),
        Param('fault.supply_scale', 1.0, 'supply voltage sag: fraction of V_app', '1', 0.0, 1.5),
        Param('fault.open_coil', 'none', 'open-circuit coil', choices=('none', 'upper', 'lower')),
        Param('fault.sensor_noise', 0.0, 'position-sensor noise (standard deviation)', 'm',
              0.0, 1e-3),
        Param('fault.sensor_quantization', 0.0, 'position-sensor quantum (0: none)', 'm',
              0.0, 1e-3),
        Param('fault.gas_spike', 0.0, 'extra cylinder pressure on the valve face', 'Pa',
              0.0, 2e7),
        Param('fault.gas_spike_duration', 0.0, 'duration of the spike, from the set', 's',
              0.0, 10.0),
        Param('fault.added_friction', 0.0, 'extra viscous friction on the valve stem',
              'N s/m', 0.0, 1e4),
        Param('fault.seed', 0, 'seed of the sensor noise', '1', 0, 2**31 - 1),
    )

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('plant', **kwargs)
        params = load_plant_params(self.value('config'))
        self.plant = Plant(params, self.value('control_period'))
        self.plant.reset('closed', current_upper=self.value('initial_current'),
                         t0=self.value('start_time'))
        self.detector = EventDetector(params.mechanics.lift)
        self.sensor = Sensor(self.plant.period, self.value('fault.seed'))
        self.plant.faults = self.faults_from_params({})
        self.since_command = 0
        self.watchdog_tripped = False
        self.pending_volts: tuple[float, float] | None = None  # the command of t_k
        self.reference: Joints | None = None  # the one of the period being stepped
        self.references = ReferenceTrack()
        self.has_reference = PublisherPresence(self, topics.REFERENCE)
        self.last_volts = (0.0, 0.0)
        self.steps = 0
        self._t0_ns = seconds_to_ns(self.value('start_time'))  # stamps: on an exact ns grid
        self._period_ns = seconds_to_ns(self.value('control_period'))
        self.paused = False  # the bench stops stepping to drain in-flight messages
        self.stop_cycle: int | None = None  # pause on reaching this engine cycle
        self.done = Future()
        self.stale_commands = 0
        self.resends = 0
        self.rejected_commands = 0
        self.events: list[dict] = []
        self.pub_clock = self.publisher(Clock, topics.CLOCK, LOOP_QOS)
        self.pub_state = self.publisher(JointState, topics.STATE, LOOP_QOS)
        self.pub_forces = self.publisher(Float64MultiArray, topics.FORCES, LOOP_QOS)
        self.pub_contacts = self.publisher(JointState, topics.CONTACTS, EVENT_QOS)
        self.pub_events = self.publisher(String, topics.VALVE_EVENTS, EVENT_QOS)
        self.pub_faults = self.publisher(String, topics.FAULTS, EVENT_QOS)
        self.joint_state_subscription(topics.COMMAND, self.on_command, LOOP_QOS)
        self.trajectory_subscription(topics.REFERENCE, self.on_reference, LOOP_QOS)
        self._pace_origin: tuple[float, float] | None = None  # (wall, sim) of the 1st step
        self._last_publish = time.monotonic()
        self._next_clock_ns = 0
        self._state = JointStateEncoder(topics.STATE_NAMES)
        self._masses = (params.mechanics.m_a, params.mechanics.m_v)
        self._forces = Float64ArrayEncoder(','.join(topics.FORCE_LABELS),
                                          len(topics.FORCE_LABELS))
        if self.value('lockstep'):
            wall_timer(self, self.value('resend_period'), self.resend)
        else:
            rtf = self.value('real_time_factor') or 1.0
            wall_timer(self, self.plant.period / rtf, self.free_run)
        self.publish()

    # -- inputs -------------------------------------------------------------------------
    @property
    def now_ns(self) -> int:
        """Stamp of t_k [ns]: start_time + k control periods, exactly."""
        return self._t0_ns + self.steps * self._period_ns

    def on_command(self, msg: Joints) -> None:
        volts = self.checked_volts(msg)
        if volts is None:
            return
        if not self.value('lockstep'):
            self.last_volts = volts
            self.since_command = 0
            if self.watchdog_tripped:
                self.watchdog_tripped = False
                self.fault('watchdog_recovered', 'commands are arriving again')
            return
        stamp = msg.stamp_ns
        if stamp != self.now_ns:
            self.stale_commands += 1
            self.get_logger().warning(
                f'command for t={stamp * 1e-9:.6f} s refused: the plant waits for '
                f't={self.plant.t:.6f} s', throttle_duration_sec=1.0)
            return
        self.pending_volts = volts
        self.try_step()

    # -- faults -------------------------------------------------------------------------
    def faults_from_params(self, changes: dict[str, Any]) -> Faults:
        """Faults from the fault.* parameters (``changes`` override the current values)."""
        get = lambda k: changes.get(f'fault.{k}', self.value(f'fault.{k}'))  # noqa: E731
        duration = get('gas_spike_duration')
        until = self.plant.t + duration if duration > 0 else -math.inf
        if 'fault.gas_spike' not in changes and 'fault.gas_spike_duration' not in changes:
            until = getattr(self.plant, 'faults', Faults()).gas_spike_until
        return Faults(get('supply_scale'), get('open_coil'), get('sensor_noise'),
                      get('sensor_quantization'), get('gas_spike'), until, get('added_friction'))

    def on_params(self, changes: dict[str, Any]) -> None:
        if any(k.startswith('fault.') for k in changes):
            faults = self.faults_from_params(changes)  # ValueError: refused, unchanged
            self.plant.faults = faults
            if 'fault.seed' in changes:
                self.sensor = Sensor(self.plant.period, changes['fault.seed'])
            self.fault('fault_injected', ', '.join(f'{k}={v}' for k, v in changes.items()))

    def checked_volts(self, msg: Joints) -> tuple[float, float] | None:
        """Command voltages, or None (rejected). Non-finite: rejected and counted;
        beyond the supply: clamped. Both publish a fault event."""
        if len(msg.effort) < 2:
            self.fault('command_malformed', f'{len(msg.effort)} efforts, expected 2')
            return None
        volts = (float(msg.effort[0]), float(msg.effort[1]))
        vs = self.plant.supply
        if -vs <= volts[0] <= vs and -vs <= volts[1] <= vs:
            return volts  # the usual case (NaN fails these comparisons)
        if not all(math.isfinite(v) for v in volts):
            self.rejected_commands += 1
            self.fault('command_non_finite', f'voltages {volts} rejected')
            return None
        self.fault('command_clamped', f'voltages {volts} clamped to +-{vs} V')
        return tuple(min(max(v, -vs), vs) for v in volts)

    def fault(self, kind: str, detail: str) -> None:
        """Publish and log a fault event."""
        self.pub_faults.publish(json_msg({'t': self.plant.t, 'kind': kind, 'detail': detail}))
        self.get_logger().warning(f'{kind}: {detail}', throttle_duration_sec=1.0)

    def on_reference(self, points: list[Joints]) -> None:
        self.has_reference.seen()
        self.references.replace(points)
        if self.value('lockstep'):
            self.try_step()

    def try_step(self) -> None:
        """Lockstep: step once the command of t_k (and its reference, if any) is in."""
        if self.paused or self.pending_volts is None:
            return
        ref = self.references.at(self.now_ns)
        if ref is None and self.has_reference():
            return
        self.reference = ref if ref is not None else self.reference
        volts, self.pending_volts = self.pending_volts, None
        self.advance(volts)

    # -- stepping -----------------------------------------------------------------------
    def free_run(self) -> None:
        if self.paused:
            return
        self.since_command += 1
        if self.since_command > self.value('watchdog_periods') and not self.watchdog_tripped:
            self.watchdog_tripped = True
            vs = self.plant.supply
            self.last_volts = (-vs, -vs)  # drive both currents to zero, then nothing
            self.fault('watchdog', f'no command for {self.value("watchdog_periods")} '
                       'periods: both coils de-energized')
        self.reference = self.references.at(self.now_ns) or self.reference  # else hold
        self.advance(self.last_volts)

    def advance(self, volts: tuple[float, float]) -> None:
        if self._pace_origin is None:  # pacing counts from the first step, not start-up
            self._pace_origin = (time.monotonic(), self.plant.t)
        ref = self.reference
        p_cyl = self._cylinder_pressure()
        impacts = self.plant.step(volts[0], volts[1], p_cyl)
        self.steps += 1
        for imp in impacts:
            msg = JointState(name=[imp.surface], velocity=[imp.speed])
            set_stamp(msg.header.stamp, seconds_to_ns(imp.time))
            self.pub_contacts.publish(msg)
        s = self.plant.signals(cylinder_pressure=p_cyl)
        if ref is not None and len(ref.position) >= 5:
            self.detect(ref, impacts, s)
            if self.stop_cycle is not None and ref.position[4] >= self.stop_cycle:
                self.paused = True
                if not self.done.done():
                    self.done.set_result(self.plant.t)
        self.pace()
        self.publish(s)

    def detect(self, ref: Joints, impacts: list, s: Signals) -> None:
        smp = sample(self.plant, s, math.degrees(ref.position[0]),
                     ref.velocity[0] * 30.0 / math.pi,  # rad/s -> rpm
                     int(ref.position[4]), ref.position[3] > 0.5, ref.position[1])
        for ev in self.detector.update(smp, impacts):
            self.publish_event(ev)

    def publish_event(self, ev) -> None:
        payload = ev.as_dict()
        self.events.append(payload)
        self.pub_events.publish(json_msg(payload))

    def pace(self) -> None:
        rtf = self.value('real_time_factor')
        if rtf <= 0.0 or not self.value('lockstep'):
            return
        wall0, sim0 = self._pace_origin
        ahead = (self.plant.t - sim0) / rtf - (time.monotonic() - wall0)
        if ahead > 1e-3:
            time.sleep(ahead)

    def publish(self, s: Signals | None = None, resend: bool = False) -> None:
        """Publish /clock (when due, re-sending or out of reference), the state and
        (optionally) the forces of t_k."""
        ns = self.now_ns
        # first period at or after each clock_period; re-sends; and whenever the reference
        # trajectory ends before t_k (a horizon shorter than clock_period): the tick is what
        # makes the reference publish, so the loop never waits for a re-send
        if ns >= self._next_clock_ns or resend or self.references.ends_before(ns):
            clock = Clock()
            set_stamp(clock.clock, ns)
            self.pub_clock.publish(clock)
            period = seconds_to_ns(self.value('clock_period'))
            self._next_clock_ns = (ns // period + 1) * period if period > 0 else ns + 1
        if s is None:
            s = self.plant.signals(cylinder_pressure=self._cylinder_pressure())
        vu, vl = self.plant.applied
        xa, xv, va, vv = self.sensor.read(s.x_a, s.x_v, s.v_a, s.v_v, self.plant.faults)
        self.pub_state.publish(self._state.encode(
            ns, (xa, xv, s.current_upper, s.current_lower), (va, vv, s.flux_upper, s.flux_lower),
            (s.force_lower - s.force_upper, s.gas, vu, vl)))
        if self.value('publish_forces'):
            m_a, m_v = self._masses
            inertia = -(m_a * s.a_a + m_v * s.a_v)  # eq (14), d'Alembert
            self.pub_forces.publish(self._forces.encode((
                s.force_upper, s.force_lower, s.spring_upper, s.spring_lower, s.stem,
                s.friction, s.gas, s.contact_upper, s.contact_lower, s.contact_seat, s.a_a,
                s.a_v, inertia)))
        self._last_publish = time.monotonic()

    def _cylinder_pressure(self) -> float | None:
        """The reference's cylinder pressure [Pa], or None (port pressure) without one."""
        ref = self.reference
        return ref.position[2] if ref is not None and len(ref.position) > 2 else None

    def resend(self) -> None:
        """Lockstep: nothing arrived for a while (start-up, lost message): re-send t_k."""
        if not self.paused and time.monotonic() - self._last_publish >= self.value('resend_period'):
            self.resends += 1
            self.publish(resend=True)

    def close(self) -> None:
        """Close the valve-event record in progress (end of run)."""
        for ev in self.detector.flush():
            self.publish_event(ev)


def main(args: list[str] | None = None) -> int:
    return run(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
