"""Shared node plumbing: parameters from specs (descriptors, checks), QoS, time, main."""
from __future__ import annotations

import json
import math
import struct
import sys
import time
from collections import Counter
from typing import Any, Callable, Sequence

import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from emva_ros.wire.cdr import Joints, JointStateDecoder, JointTrajectoryDecoder
from emva_ros.core.lockstep import ReferenceTrack
from emva_ros.core.params import ConfigError
from emva_ros.core.reference import ReferenceSample
from emva_ros.core.settings import Spec
from emva_ros.nodes import planner
from emva_ros.wire import schema

# Control-loop topics: reliable (lockstep must lose nothing), keep last 1000: a recorder in
# another process that lags (a disk flush) loses nothing from a 1 kHz topic for a second.
LOOP_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
# Events: reliable, deeper queue (bursty, all must be recorded).
EVENT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST)
# emva/batch: reliable, a second of batches kept for a logger that falls behind.
BATCH_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST)
# Recording: reliable, keep everything until written (a recorder loses nothing).
RECORD_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        history=HistoryPolicy.KEEP_ALL)
# Latched (the plant's description): reliable, transient local, the last message kept.
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
LATCHED_RECORD_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                history=HistoryPolicy.KEEP_ALL,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)


def descriptor(spec: Spec) -> ParameterDescriptor:
    """The ROS parameter descriptor of a spec: description with unit, range, read-only."""
    d = ParameterDescriptor(name=spec.name, read_only=not spec.live,
                            description=spec.doc + (f' [{spec.unit}]' if spec.unit else ''))
    d.additional_constraints = spec.allowed()
    lo = spec.lo if spec.lo is not None else -math.inf
    hi = spec.hi if spec.hi is not None else math.inf
    if spec.kind is float and (spec.lo is not None or spec.hi is not None):
        d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi),
                                                     step=0.0)]
    elif spec.kind is int and spec.lo is not None and spec.hi is not None:
        d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
    return d


class CountingPublisher:
    """Wraps an rclpy publisher; counts each publish under the topic's full name."""

    def __init__(self, pub: Any, counter: Counter, name: str) -> None:
        self.pub, self.counter, self.name = pub, counter, name

    def publish(self, msg: Any) -> None:
        self.pub.publish(msg)
        self.counter[self.name] += 1


class ParamNode(Node):
    """A Node whose parameters are declared from ``SPECS`` (core.settings).

    A set is validated in the on-set callback (each spec, then ``validate`` for what
    depends on several values; a refusal names the parameter and changes nothing) and
    applied in the post-set callback (``apply``), as rclpy intends. Values given at
    start-up (``-p``, a params file) pass the same checks: a refusal raises ``ConfigError``,
    which ``run`` prints as one line (exit 2). Numbers given as integers for a float
    parameter are taken as floats.
    """

    SPECS: Sequence[Spec] = ()
    # a stop signal while the node is being built ends the process at once (``run``):
    # false for a node whose constructor opens what its ``close`` must finish (a bag)
    STOP_WHILE_BUILDING = True

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.sent: Counter[str] = Counter()
        self._specs = {s.name: s for s in self.SPECS}
        self._started = False
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._after_set)
        where = self.get_fully_qualified_name()
        overrides = self._parameter_overrides  # rclpy's start-up values, by name
        for spec in self.SPECS:
            given = overrides.get(spec.name)
            if given is not None and spec.coerce(given.value) is not given.value:
                overrides[spec.name] = Parameter(spec.name, value=spec.coerce(given.value))
            try:
                self.declare_parameter(spec.name, spec.default, descriptor(spec))
            except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
                # the reason a live set of the same value gets (rclpy's range check, ours)
                why = _reason(exc)
                why = why[len(spec.name) + 2:] if why.startswith(f'{spec.name}: ') else why
                raise ConfigError(where, spec.name, why) from None
        # values read in the loop come from this cache, kept current after every set
        self._values = {s.name: self.get_parameter(s.name).value for s in self.SPECS}
        why = self.validate(dict(self._values))
        if why:
            raise ConfigError(where, why.split(': ', 1)[0], why.split(': ', 1)[-1])
        self._started = True

    def publisher(self, msg_type: type, topic: str, qos: QoSProfile,
                  **kwargs: Any) -> 'CountingPublisher':
        """A publisher that counts what it sends (``self.sent[absolute topic]``); keyword
        arguments go to ``create_publisher`` (e.g. ``event_callbacks``)."""
        return CountingPublisher(self.create_publisher(msg_type, topic, qos, **kwargs),
                                 self.sent, self.resolve_topic_name(topic))

    def joint_state_subscription(self, topic: str, callback: Callable[[Joints], None],
                                 qos: QoSProfile,
                                 tap: Callable[[bytes], None] | None = None) -> Any:
        """Subscribe to a JointState loop topic, decoded by ``emva_ros.wire.cdr`` (no rclpy
        message objects: see there); an undecodable message is logged and dropped.
        ``tap`` (if given) sees every message's bytes first."""
        return self._decoded_subscription(JointState, topic, JointStateDecoder(), callback,
                                          qos, tap)

    def reference_subscription(self, track: ReferenceTrack[ReferenceSample],
                               presence: PublisherPresence, then: Callable[[], None]) -> Any:
        """Keep ``track`` holding the newest emva/reference trajectory (as core reference
        samples, see ``wire.schema``), note its publisher, then call ``then``. A trajectory
        of another layout is logged and dropped."""
        def on_points(points: list[Joints]) -> None:
            presence.seen()
            try:
                samples = [schema.reference_sample(p) for p in points]
            except ValueError as exc:
                self.get_logger().error(f'{schema.REFERENCE}: {exc}', throttle_duration_sec=1.0)
                return
            track.replace([p.stamp_ns for p in points], samples)
            then()
        return self._decoded_subscription(JointTrajectory, schema.REFERENCE,
                                          JointTrajectoryDecoder(), on_points, LOOP_QOS)

    def _decoded_subscription(self, msg_type: type, topic: str, decode: Callable[[bytes], Any],
                              callback: Callable[[Any], None], qos: QoSProfile,
                              tap: Callable[[bytes], None] | None = None) -> Any:
        def on_data(data: bytes) -> None:
            if tap is not None:
                tap(data)
            try:
                decoded = decode(data)
            except (ValueError, struct.error) as exc:
                self.get_logger().error(f'{topic}: undecodable {msg_type.__name__} dropped: '
                                        f'{exc}', throttle_duration_sec=1.0)
                return
            callback(decoded)
        return self.create_subscription(msg_type, topic, on_data, qos, raw=True)

    def value(self, name: str) -> Any:
        """Current value of a declared parameter."""
        return self._values[name]

    def _on_set(self, params: list) -> SetParametersResult:
        changes = {}
        for prm in params:
            spec = self._specs.get(prm.name)
            if spec is None:
                continue  # use_sim_time and other rclpy parameters
            reason = spec.check(prm.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            changes[prm.name] = prm.value
        if self._started and changes:
            reason = self.validate({**self._values, **changes})
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _after_set(self, params: list) -> None:
        if not self._started:  # declaring: the cache is built after
            return
        changes = {p.name: p.value for p in params if p.name in self._specs}
        self._values.update(changes)
        if changes:
            self.apply(changes)

    def validate(self, values: dict[str, Any]) -> str | None:
        """Why ``values`` (every parameter, with a set's changes) cannot be used, naming a
        parameter (``'name: reason'``), or None. Called before anything changes."""
        return None

    def apply(self, changes: dict[str, Any]) -> None:
        """Put validated changes into effect (must not fail)."""


def _reason(exc: Exception) -> str:
    """The reason rclpy gives in a parameter exception."""
    text = str(exc)
    return text.split('Reason: ', 1)[-1].rsplit(': ', 1)[0]


def wall_timer(node: Node, period: float, callback: Callable[[], None]):
    """A timer on the steady (wall) clock, independent of use_sim_time."""
    return node.create_timer(period, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))


def stamp_ns(stamp) -> int:
    """builtin_interfaces/Time to integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def set_stamp(stamp, ns: int) -> None:
    """Write integer nanoseconds into a builtin_interfaces/Time."""
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)


def seconds_to_ns(t: float) -> int:
    """Simulated seconds to integer nanoseconds (rounded, exact for the 100 us grid)."""
    return int(round(t * 1e9))


class PublisherPresence:
    """Whether ``topic`` has a publisher, asked of the ROS graph at most every ``period``
    seconds of wall time (the graph query costs more than a control step's work)."""

    def __init__(self, node: Node, topic: str, period: float = 0.1) -> None:
        self.node, self.topic, self.period = node, topic, period
        self.value, self.next = False, 0.0

    def __call__(self) -> bool:
        now = time.monotonic()
        if now >= self.next:
            self.value = self.node.count_publishers(self.topic) > 0
            self.next = now + self.period
        return self.value

    def seen(self) -> None:
        """A message arrived: a publisher exists (until the next graph query says not)."""
        self.value = True


def json_msg(payload: dict) -> String:
    """A std_msgs/String carrying compact JSON."""
    return String(data=json.dumps(payload, separators=(',', ':'), allow_nan=False,
                                  default=float))


def settle(node: Node, timeout: float = 1.0) -> None:
    """Before a node goes: wait (at most ``timeout`` s in all) until every reliable
    subscriber acknowledged what its publishers sent. A subscriber in another process (a
    logger) otherwise loses the last messages when the publisher is destroyed."""
    from rclpy.duration import Duration
    end = time.monotonic() + timeout
    for pub in node.publishers:
        left = end - time.monotonic()
        if left <= 0 or not rclpy.ok(context=node.context):
            return
        try:
            pub.wait_for_all_acked(Duration(seconds=left))
        except Exception:  # noqa: BLE001 - best effort on the way out (rmw without acks)
            return


def drain(executor: Any, node: Any, idle: int = 4, spin: float = 0.025,
          limit: float = 3.0) -> None:
    """A recorder asked to stop first takes what is already delivered: spin until
    ``idle`` spins in a row (each waiting up to ``spin`` s for work) bring no message in
    (at most ``limit`` s). Counted in spins, not wall time: a process starved of the CPU
    while its queue fills still takes it all."""
    end, quiet = time.monotonic() + limit, 0
    while quiet < idle and time.monotonic() < end:
        before = node.received
        executor.spin_once(timeout_sec=spin)
        quiet = quiet + 1 if node.received == before else 0


def run(make_node: Callable[..., Node], args: list[str] | None = None) -> int:
    """Standard entry point: init, build, spin, clean shutdown; config errors in one line
    (exit 2). SIGINT or SIGTERM stops it cleanly (the node's ``close`` runs: a bag is
    finalized) with exit status 130 or 143; a second signal stops it at once, and so does
    the first while the node is still being built (unless ``STOP_WHILE_BUILDING`` is
    false)."""
    from rclpy.signals import SignalHandlerOptions

    from emva_ros.stop import StopSignals
    with StopSignals() as stop:
        try:
            with rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO):
                interruptible = getattr(make_node, 'STOP_WHILE_BUILDING', False)
                if interruptible:
                    # numba's code loaded first: a stop raised inside its loader's
                    # callbacks is swallowed with a traceback printed (measured)
                    from emva_ros.core.params import load_plant_params
                    from emva_ros.tools.install import warm_dynamics
                    warm_dynamics(load_plant_params('paper.yaml'))
                # a stop while the node is built (the controller's flight plans: seconds,
                # more on a loaded machine) ends it at once: there is nothing yet to close
                stop.interrupt = interruptible
                try:
                    node = make_node()
                except ConfigError as exc:
                    print(f'error: {exc}', file=sys.stderr)
                    return 2
                stop.interrupt = False
                from rclpy.experimental import EventsExecutor
                executor = EventsExecutor()
                executor.add_node(node)
                try:
                    # short spins notice a stop request within 0.1 s
                    while rclpy.ok() and not stop.requested:
                        executor.spin_once(timeout_sec=0.1)
                finally:  # close the node's work, then tear down in order, context last
                    if stop.requested and hasattr(node, 'received'):
                        drain(executor, node)
                    close = getattr(node, 'close', None)
                    if close:
                        close()
                    settle(node)
                    executor.shutdown()
                    node.destroy_node()
                    # the EventsExecutor's destructor shuts it down again: let it run
                    # while the context is still valid (a plant process once aborted in
                    # it, at exit)
                    del executor
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            planner.stop()  # a plan in progress is not waited for at exit
    return stop.exit_code
