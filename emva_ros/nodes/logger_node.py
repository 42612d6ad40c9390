"""logger: records bench topics into a rosbag2 bag (MCAP storage) without deserializing.

Subscribes to each topic with ``raw=True`` (the CDR bytes as received) and writes them with
``emva_ros.wire.bag.BagWriter``. Log times: with ``use_sim_time`` (the bench), the simulated
time of the message, that is its header stamp (or a Clock's value), and for messages
without one the newest simulated time the logger knows (its clock, or the newest stamp it
recorded; before any, such messages wait for it): /clock ticks only every
``clock_period``, the stamps every control period.
Without ``use_sim_time``: the node's (system) time, as rosbag2 records by default.
With ``batched`` (the default) the per-period topics (emva/state, sensors, forces,
command) come from the plant's emva/batch, one message per clock_period
(msg_docs/batch.md), when a plant publishes one (the first batch, or a batch publisher
seen with the topic's, decides; with none, the topic is subscribed to as any other). Each
entry is written as the message it carries, at the log time it carries (under
``use_sim_time``; else at the batch's arrival): the bag is the one a per-period
subscription records, and the loop pays one delivery a millisecond for it.
``recording`` starts and stops it live (each start opens a new bag); files split at
``max_file_size`` or after ``max_bag_duration`` of log time (as ``ros2 bag record
--max-bag-size/--max-bag-duration``), chunks optionally zstd or lz4 compressed; the
open chunk is flushed every ``flush_interval`` of wall time, so a
SIGKILL loses at most that much. Ctrl-C / SIGTERM / shutdown close the bag (metadata.yaml
written).
"""
from __future__ import annotations

import datetime
import importlib
from collections import Counter
from pathlib import Path
from typing import Any

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                QosReliability, QosTime)

from emva_ros.core.settings import Spec
from emva_ros.nodes.common import LATCHED_RECORD_QOS, RECORD_QOS, ParamNode, run, wall_timer
from emva_ros.wire import schema
from emva_ros.wire.bag import INFINITE, BagError, BagWriter, bag_path, leading_stamp
from emva_ros.wire.batch import decode_batch
from emva_ros.wire.cdr import leading_time_ns

# every bench topic but the batch (its entries are recorded as the messages they carry)
DEFAULT_TOPICS = [schema.absolute(t) for t in schema.TYPES if t != schema.BATCH]
BATCHED = tuple(schema.absolute(t) for t in schema.BATCHED)


def as_bag_qos(profile: Any) -> Qos:
    """An rclpy QoSProfile (as the graph reports a publisher's) as rosbags' Qos."""
    def time(d: Any) -> QosTime:
        ns = d.nanoseconds
        if ns >= 0x7FFFFFFF * 10**9:  # the rmw's (or a Foxy-era DDS's) infinite
            return INFINITE
        return QosTime(ns // 10**9, ns % 10**9)
    return Qos(QosHistory(profile.history.value), profile.depth,
               QosReliability(profile.reliability.value),
               QosDurability(profile.durability.value), time(profile.deadline),
               time(profile.lifespan), QosLiveliness(profile.liveliness.value),
               time(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


def message_class(msgtype: str) -> type:
    """'sensor_msgs/msg/JointState' -> the Python message class."""
    pkg, sub, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{sub}'), name)


class LoggerNode(ParamNode):
    """Writes every message of the configured topics into the current bag."""

    STOP_WHILE_BUILDING = False  # its constructor opens the bag: a stop closes it, after
    SPECS = (
        Spec('topics', DEFAULT_TOPICS, doc='topics to record (absolute names)'),
        Spec('output_dir', 'bags', doc='directory that receives the bag directories'),
        Spec('bag_name', '', doc='bag directory name (empty: emva_<date>_<time>)'),
        Spec('recording', True, doc='record now (false: stop and close the bag)'),
        Spec('max_file_size', 0, 'bytes', 0, 1 << 40,
             doc='split into a new .mcap beyond this size (0: never)'),
        Spec('flush_interval', 0.5, 's', 0.01, 60.0,
             doc='wall time between flushes to disk (crash safety)'),
        Spec('chunk_size', 1 << 20, 'bytes', 1024, 1 << 30, doc='MCAP chunk size'),
        Spec('max_bag_duration', 0.0, 's', 0.0, 1e9,
             doc='split into a new .mcap after this much log time (0: never)'),
        Spec('compression', 'none', choices=('none', 'zstd', 'lz4'),
             doc='MCAP chunk compression (rosbag2 storage config compression)'),
        Spec('batched', True, live=False,
             doc='take the per-period topics (emva/state, sensors, forces, command) from '
             "the plant's emva/batch instead of subscribing to each (msg_docs/batch.md)"),
    )

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('logger', **kwargs)
        self.bag: BagWriter | None = None
        self.bags: list[Path] = []
        self.received = 0
        self.written = 0
        self.written_by_topic: Counter[str] = Counter()
        self.errors: list[str] = []
        self.recorded_topics: dict[str, str] = {}  # subscribed topic -> type
        self.newest = 0  # newest simulated time recorded [ns] (use_sim_time)
        # under sim time, recording /clock makes ``newest`` at least the clock's time
        self.newest_has_clock = False
        self.early: list[tuple[str, bytes]] = []  # unstamped, before any simulated time
        self._subs = []
        self._pending = list(self.value('topics'))
        # per-period topics that may come in emva/batch, and those that do
        self.batchable = set(BATCHED) & set(self._pending) if self.value('batched') else set()
        self.batched: set[str] = set()
        if self.batchable:
            self._subs.append(self.create_subscription(
                message_class(schema.TYPES[schema.BATCH]), schema.absolute(schema.BATCH),
                self.on_batch, RECORD_QOS, raw=True))
        wall_timer(self, self.value('flush_interval'), self.flush)
        wall_timer(self, 0.5, self.subscribe_pending)
        if self.value('recording'):
            self.start()
        self.subscribe_pending()

    # -- bag lifecycle ------------------------------------------------------------------
    def start(self) -> None:
        name = self.value('bag_name') or \
            datetime.datetime.now().strftime('emva_%Y%m%d_%H%M%S_%f')
        if self.bags:  # a restart never overwrites the previous bag
            name = f'{name}_{len(self.bags)}'
        try:
            path = bag_path(self.value('output_dir'), name)
            self.bag = BagWriter(path, self.value('max_file_size'), self.value('chunk_size'),
                                 self.value('compression'),
                                 int(self.value('max_bag_duration') * 1e9))
        except BagError as exc:
            self.report(str(exc))
            return
        for name, msgtype in self.recorded_topics.items():
            self.bag.add_topic(name, msgtype, self.offers(name))
        self.bags.append(path)
        self.get_logger().info(f'recording to {path}')

    def stop(self) -> None:
        self.release_early(0)  # no simulated time ever came: keep them, at 0
        if self.bag is not None:
            try:
                path = self.bag.close()
                self.get_logger().info(f'bag closed: {path}')
            except OSError as exc:
                self.report(f'closing {self.bag.path}: {exc}')
            self.bag = None

    def close(self) -> None:
        """End of run (shutdown, Ctrl-C, SIGTERM): a valid bag is left behind."""
        self.stop()

    def stats(self) -> dict[str, Any]:
        """Bags written, messages written (in all and per topic), recorded topics, errors."""
        return {'bags': [str(b) for b in self.bags], 'written': self.written,
                'by_topic': dict(self.written_by_topic), 'topics': dict(self.recorded_topics),
                'errors': list(self.errors)}

    def report(self, text: str) -> None:
        self.errors.append(text)
        self.get_logger().error(text)

    def apply(self, changes: dict[str, Any]) -> None:
        if 'recording' in changes:
            if changes['recording'] and self.bag is None:
                self.start()
            elif not changes['recording']:
                self.stop()

    # -- subscriptions ------------------------------------------------------------------
    def subscribe_pending(self) -> None:
        """Subscribe to configured topics whose type is known (or now in the graph)."""
        if not self._pending:
            return
        graph = dict(self.get_topic_names_and_types())
        for name in list(self._pending):
            msgtype = schema.TYPES.get(name.lstrip('/')) or schema.TYPES.get(name) or \
                (graph.get(name) or [None])[0]
            if msgtype is None:
                continue
            if name in self.batchable:  # from the batch, if a plant publishes one
                if self.count_publishers(name) == 0:
                    continue  # no source yet: the first batch or publisher decides
                if self.count_publishers(schema.absolute(schema.BATCH)) > 0:
                    self._take_from_batch(name)
                    continue
            sub = self.create_subscription(message_class(msgtype), name,
                                           self._writer(name, msgtype),
                                           LATCHED_RECORD_QOS if name.lstrip('/') in
                                           schema.LATCHED else RECORD_QOS, raw=True)
            if name == schema.CLOCK and self.get_parameter('use_sim_time').value:
                self.newest_has_clock = True
            self._subs.append(sub)
            self._declare(name, msgtype)

    def _take_from_batch(self, name: str) -> None:
        self.batched.add(name)
        self._declare(name, schema.TYPES[name.lstrip('/')])

    def _declare(self, name: str, msgtype: str) -> None:
        """A topic now recorded: in the bag (and every later one), off the pending list."""
        self.recorded_topics[name] = msgtype
        self._pending.remove(name)
        if self.bag is not None:
            self.bag.add_topic(name, msgtype, self.offers(name))

    def offers(self, name: str):
        """How the bag learns what the publishers of ``name`` offer (asked at the
        topic's first message, when they exist), as rosbag2 records it."""
        return lambda: [as_bag_qos(i.qos_profile)
                        for i in self.get_publishers_info_by_topic(name)]

    def _writer(self, name: str, msgtype: str):
        clock = self.get_clock()
        sim_time = self.get_parameter('use_sim_time').value
        stamped = leading_stamp(msgtype) and sim_time

        def write(data: bytes) -> None:
            self.received += 1
            if self.bag is None:
                return
            if stamped:
                t = leading_time_ns(data)
                self.note_time(t)
            else:  # max(clock, newest): newest alone if it follows the recorded /clock
                t = self.newest if self.newest_has_clock else \
                    max(clock.now().nanoseconds, self.newest)
                if t == 0 and sim_time:  # no simulated time yet (start-up): hold it
                    self.early.append((name, data))
                    return
            self.record(name, t, data)
        return write

    def on_batch(self, data: bytes) -> None:
        """Write each entry of an emva/batch as the message it carries (msg_docs/batch.md)."""
        sim_time = self.get_parameter('use_sim_time').value
        now = None if sim_time else self.get_clock().now().nanoseconds
        try:
            entries = list(decode_batch(data))
        except ValueError as exc:
            self.report(f'{schema.absolute(schema.BATCH)}: {exc}; batch dropped')
            return
        for topic, t, raw in entries:
            if topic not in self.batched:
                if topic not in self.batchable or topic not in self._pending:
                    continue  # not recorded, or recorded from its own subscription
                self._take_from_batch(topic)
            self.received += 1
            if self.bag is None:
                continue
            if sim_time:
                self.note_time(t)
            self.record(topic, t if sim_time else now, raw)

    def note_time(self, t: int) -> None:
        """A recorded simulated time [ns]: the newest known, and once there is one, the
        unstamped messages held for want of it are written."""
        if t > self.newest:
            self.newest = t
            if self.early:
                self.release_early(t)

    def release_early(self, t: int) -> None:
        """Write the unstamped messages held for want of a simulated time, at ``t``."""
        early, self.early = self.early, []
        for topic, raw in early:
            if self.bag is not None:  # a failed write stops recording
                self.record(topic, t, raw)

    def record(self, topic: str, t: int, data: bytes) -> None:
        """Write one message into the bag; a failing disk stops recording, reported."""
        try:
            self.bag.write(topic, t, data)
            self.written += 1
            self.written_by_topic[topic] += 1
        except (OSError, BagError) as exc:
            self.report(f'write to {self.bag.path} failed: {exc}; recording stopped')
            self.bag = None

    def flush(self) -> None:
        if self.bag is not None:
            try:
                self.bag.flush()
            except OSError as exc:
                self.report(f'flush of {self.bag.path} failed: {exc}; recording stopped')
                self.bag = None


def main(args: list[str] | None = None) -> int:
    return run(LoggerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
