"""Shared node plumbing: declared parameters with descriptors and checks, QoS, time, main."""
from __future__ import annotations

import json
import math
import struct
import sys
import time
from bisect import bisect_right
from collections import Counter
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from emva_ros.cdr import Joints, JointStateDecoder, JointTrajectoryDecoder
from emva_ros.core.params import ConfigError

# Control-loop topics: reliable, keep last 10 (lockstep must lose nothing).
LOOP_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
# Events: reliable, deeper queue (bursty, all must be recorded).
EVENT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST)
# Recording: reliable, keep everything until written (a recorder loses nothing).
RECORD_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        history=HistoryPolicy.KEEP_ALL)


@dataclass(frozen=True)
class Param:
    """A node parameter: default, unit, description and what is allowed."""

    name: str
    default: Any
    description: str
    unit: str = ''
    lo: float | None = None
    hi: float | None = None
    choices: Sequence[str] = ()
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(name=self.name, read_only=self.read_only,
                                description=f'{self.description}'
                                + (f' [{self.unit}]' if self.unit else ''))
        if self.choices:
            d.additional_constraints = f'one of: {", ".join(self.choices)}'
        elif self.lo is not None:
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                d.integer_range = [IntegerRange(from_value=int(self.lo), to_value=int(self.hi),
                                                step=1)]
            else:
                d.floating_point_range = [FloatingPointRange(from_value=float(self.lo),
                                                             to_value=float(self.hi), step=0.0)]
            d.additional_constraints = f'{self.lo} <= {self.name} <= {self.hi} {self.unit}'
        return d

    def check(self, value: Any) -> str | None:
        """Why ``value`` is refused, or None."""
        if self.read_only:
            return f'{self.name} is read-only while running'
        if self.choices and value not in self.choices:
            return f'{self.name}: {value!r} is not one of {list(self.choices)}'
        if self.lo is not None and isinstance(value, (int, float)) and not isinstance(value, bool):
            if not (math.isfinite(value) and self.lo <= value <= self.hi):
                return f'{self.name}: {value} is outside [{self.lo}, {self.hi}] {self.unit}'
        return None


class CountingPublisher:
    """Wraps an rclpy publisher; counts each publish under the topic's full name."""

    def __init__(self, pub: Any, counter: Counter, name: str) -> None:
        self.pub, self.counter, self.name = pub, counter, name

    def publish(self, msg: Any) -> None:
        self.pub.publish(msg)
        self.counter[self.name] += 1


class ParamNode(Node):
    """A Node whose parameters are declared from ``Param`` specs and checked on set.

    A refused set returns a ``SetParametersResult`` whose reason names the parameter and
    what is allowed; nothing changes. Accepted sets are passed to ``on_params``.
    """

    PARAMS: Sequence[Param] = ()

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.sent: Counter[str] = Counter()
        self._specs = {p.name: p for p in self.PARAMS}
        for p in self.PARAMS:
            self.declare_parameter(p.name, p.default, p.descriptor())
        # values read in the loop come from this cache, kept current after every set
        self._values = {p.name: self.get_parameter(p.name).value for p in self.PARAMS}
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._after_set)

    def publisher(self, msg_type: type, topic: str, qos: QoSProfile) -> 'CountingPublisher':
        """A publisher that counts what it sends (``self.sent[absolute topic]``)."""
        return CountingPublisher(self.create_publisher(msg_type, topic, qos), self.sent,
                                 self.resolve_topic_name(topic))

    def joint_state_subscription(self, topic: str, callback: Callable[[Joints], None],
                                 qos: QoSProfile) -> Any:
        """Subscribe to a JointState loop topic, decoded by ``emva_ros.cdr`` (no rclpy
        message objects: see there); an undecodable message is logged and dropped."""
        return self._decoded_subscription(JointState, topic, JointStateDecoder(), callback,
                                          qos)

    def trajectory_subscription(self, topic: str, callback: Callable[[list[Joints]], None],
                                qos: QoSProfile) -> Any:
        """Subscribe to a JointTrajectory (the reference), decoded into stamped points."""
        return self._decoded_subscription(JointTrajectory, topic, JointTrajectoryDecoder(),
                                          callback, qos)

    def _decoded_subscription(self, msg_type: type, topic: str, decode: Callable[[bytes], Any],
                              callback: Callable[[Any], None], qos: QoSProfile) -> Any:
        def on_data(data: bytes) -> None:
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

    def _after_set(self, params: list) -> None:
        for prm in params:
            if prm.name in self._values:
                self._values[prm.name] = prm.value

    def _on_set(self, params: list) -> SetParametersResult:
        for prm in params:
            spec = self._specs.get(prm.name)
            if spec is None:
                continue  # use_sim_time and other rclpy parameters
            reason = spec.check(prm.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        try:
            self.on_params({p.name: p.value for p in params if p.name in self._specs})
        except Exception as exc:  # noqa: BLE001 - any failure refuses the set, unchanged
            names = ', '.join(p.name for p in params)
            return SetParametersResult(successful=False, reason=f'{names}: {exc}')
        return SetParametersResult(successful=True)

    def on_params(self, changes: dict[str, Any]) -> None:
        """Apply accepted changes (raise ValueError to refuse them)."""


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


class ReferenceTrack:
    """The newest reference trajectory, sampled and held: the reference at t is its newest
    point at or before t, once a point at or after t has arrived (the trajectory covers
    t). Each trajectory replaces the one before (it starts at the plant's present)."""

    def __init__(self) -> None:
        self.stamps: list[int] = []
        self.points: list[Joints] = []

    def replace(self, points: list[Joints]) -> None:
        if points:
            self.points, self.stamps = points, [p.stamp_ns for p in points]

    def ends_before(self, ns: int) -> bool:
        """True if a trajectory has arrived and ends before ``ns`` (it ran out)."""
        return bool(self.stamps) and self.stamps[-1] < ns

    def at(self, ns: int) -> Joints | None:
        """The reference at ``ns``, or None if the trajectory does not cover it."""
        stamps = self.stamps
        if not stamps or stamps[-1] < ns or stamps[0] > ns:
            return None
        return self.points[bisect_right(stamps, ns) - 1]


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


def run(make_node: Callable[..., Node], args: list[str] | None = None) -> int:
    """Standard entry point: init, build, spin, clean shutdown; config errors in one line."""
    try:
        with rclpy.init(args=args):
            try:
                node = make_node()
            except ConfigError as exc:
                print(f'error: {exc}', file=sys.stderr)
                return 2
            from rclpy.experimental import EventsExecutor
            executor = EventsExecutor()
            executor.add_node(node)
            try:
                # EventsExecutor.spin() does not return when SIGINT shuts the context
                # down; short spins notice it within 0.1 s
                while rclpy.ok():
                    executor.spin_once(timeout_sec=0.1)
            finally:
                close = getattr(node, 'close', None)
                if close:
                    close()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    return 0
