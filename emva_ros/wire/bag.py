"""A rosbag2 bag writer (MCAP storage, ros2 profile) that needs no ROS install.

Layout as rosbag2 writes it: a directory holding ``metadata.yaml`` and one or more
``<name>_<n>.mcap`` files. MCAP: profile ``ros2``, schemas ``ros2msg`` (the message
definitions rosbag2 stores), messages ``cdr`` as received (no re-serialization), channel
metadata ``offered_qos_profiles`` and ``topic_type_hash``, and before each file's end the
``rosbag2`` Metadata record (``serialized_metadata``: the bag's metadata as YAML, and
``ROS_DISTRO``). Times are nanoseconds (the bench: simulated time).

``metadata.yaml`` follows rosbag2_storage's version 9 (``yaml.hpp``, ``qos.cpp``): each
topic's ``offered_qos_profiles`` is a YAML *sequence* of QoS maps whose policies are
names (``keep_last``, ``reliable``, ``volatile``, ``automatic``); in the MCAP channel
metadata the same sequence is a YAML string, as rosbag2's MCAP plugin stores it. The QoS
maps are rosbags' ``dump_qos_v9``. A topic's offered QoS is what its publishers offer
when its first message is written (``add_topic(offered=...)``).

The MCAP records are written by ``mcap_file.McapFile``. Crash safety: ``flush()`` ends
the open chunk and leaves a provisional trailer, so after SIGKILL the ``.mcap`` is
readable by rosbags and by the mcap readers up to the last flush: the worst-case loss is
one flush interval. ``metadata.yaml`` is written on
``close()`` and at every file split.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from typing import Callable, Sequence

import yaml
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                QosReliability, QosTime)
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys import Stores, get_typestore

from emva_ros.wire.mcap_file import McapFile

_TYPESTORE = get_typestore(Stores.ROS2_KILTED)
_NAME = re.compile(r'^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$')

ROS_DISTRO = 'kilted'
INFINITE = QosTime(9223372036, 854775807)  # RMW_DURATION_INFINITE
UNSPECIFIED = QosTime(0, 0)  # RMW_DURATION_UNSPECIFIED (the rmw default)


def qos(depth: int, reliable: bool = True, transient_local: bool = False) -> Qos:
    """A keep-last QoS offer with default deadline, lifespan and liveliness."""
    return Qos(QosHistory.KEEP_LAST, depth,
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               UNSPECIFIED, UNSPECIFIED, QosLiveliness.AUTOMATIC, UNSPECIFIED, False)


Offers = Sequence[Qos] | Callable[[], Sequence[Qos]]


def qos_text(offers: Sequence[Qos]) -> str:
    """The offers as rosbag2's MCAP plugin stores them in channel metadata (a YAML
    sequence in a string; '' for none)."""
    maps = dump_qos_v9(list(offers))
    return yaml.safe_dump(maps, sort_keys=False).strip() if maps else ''


class BagError(RuntimeError):
    """The bag cannot be created or written (the message says why and where)."""


def message_definition(msgtype: str) -> tuple[str, str]:
    """(ros2msg text with dependencies, RIHS01 type hash) of a standard message type."""
    text, _ = _TYPESTORE.generate_msgdef(msgtype, ros_version=2)
    return text, _TYPESTORE.hash_rihs01(msgtype)


def leading_stamp(msgtype: str) -> bool:
    """True if the type starts with a time (a std_msgs/Header, or a Time as in Clock), which
    ``cdr.leading_time_ns`` reads from the serialized message."""
    first = _TYPESTORE.fielddefs[msgtype][1][0][1][1]
    return first in ('std_msgs/msg/Header', 'builtin_interfaces/msg/Time')


def bag_path(output_dir: str | os.PathLike, name: str) -> Path:
    """The bag directory for ``name`` inside ``output_dir``; refuses names that escape
    it or bags that already exist."""
    if not _NAME.match(name) or name in ('.', '..'):
        raise BagError(f'bag name {name!r} must be 1-128 of [A-Za-z0-9_.-], not starting '
                       'with a dot or dash')
    path = Path(output_dir) / name
    if path.exists():
        raise BagError(f'{path} already exists: a bag is never overwritten')
    return path


@dataclass
class _Topic:
    name: str
    msgtype: str
    source: Offers  # the offers, or how to learn them when the first message comes
    definition: str  # ros2msg text with dependencies
    digest: str  # RIHS01 type hash
    offers: tuple[Qos, ...] | None = None  # fixed when the topic is first registered
    schema_id: int = 0
    channel_id: int = 0
    count: int = 0

    def offered(self) -> tuple[Qos, ...]:
        """The offers (asked once: what the publishers offered at the first message)."""
        if self.offers is None:
            src = self.source
            self.offers = tuple(src() if callable(src) else src)
        return self.offers


@dataclass
class _File:
    path: Path
    writer: McapFile


class BagWriter:
    """Write serialized messages into a rosbag2 MCAP bag directory."""

    def __init__(self, path: str | os.PathLike, max_file_size: int = 0,
                 chunk_size: int = 1 << 20, compression: str = 'none',
                 max_duration_ns: int = 0) -> None:
        self.path = Path(path)
        self.max_file_size, self.chunk_size = max_file_size, chunk_size
        self.max_duration_ns = max_duration_ns
        self._file_t0: int | None = None  # first log time in the open file
        self.compression = compression
        try:
            self.path.mkdir(parents=True, exist_ok=False)
        except FileExistsError:
            raise BagError(f'{self.path} already exists: a bag is never overwritten') from None
        except OSError as exc:
            raise BagError(f'cannot create bag {self.path}: {exc.strerror or exc}') from None
        self.topics: dict[str, _Topic] = {}
        self.files: list[dict] = []
        self.file: _File | None = None
        self._open_file()

    # -- files --------------------------------------------------------------------------
    def _open_file(self) -> None:
        path = self.path / f'{self.path.name}_{len(self.files)}.mcap'
        try:
            raw = open(path, 'w+b')  # noqa: SIM115 - closed by McapFile.finish
        except OSError as exc:
            raise BagError(f'cannot write {path}: {exc.strerror or exc}') from None
        writer = McapFile(raw, 'ros2', 'emva_ros', self.chunk_size, self.compression)
        self.file = _File(path, writer)
        for topic in self.topics.values():
            if topic.offers is not None:  # written to before: in every file from its start
                self._register(topic)

    def _register(self, topic: _Topic) -> None:
        w = self.file.writer
        topic.schema_id = w.add_schema(topic.msgtype, 'ros2msg', topic.definition.encode())
        topic.channel_id = w.add_channel(
            topic.name, 'cdr', topic.schema_id,
            {'offered_qos_profiles': qos_text(topic.offered()),
             'topic_type_hash': topic.digest})

    def _close_file(self) -> None:
        f = self.file
        w = f.writer
        w.end_chunk()
        start = w.t0 if w.message_count else 0
        self.files.append({'path': f.path.name,
                           'starting_time': {'nanoseconds_since_epoch': start},
                           'duration': {'nanoseconds': max(w.t1 - start, 0)},
                           'message_count': w.message_count})
        w.add_metadata('rosbag2', {'serialized_metadata': yaml.safe_dump(
            self.metadata(), sort_keys=False).strip(), 'ROS_DISTRO': ROS_DISTRO})
        w.finish()
        self.file = None

    # -- writing ------------------------------------------------------------------------
    def add_topic(self, name: str, msgtype: str, offered: Offers = (qos(10),)) -> None:
        """Declare a topic (absolute name, e.g. '/emva/state', type 'pkg/msg/Type') and
        the QoS its publishers offer (or a function that tells, asked at its first
        message); its channel is written then."""
        if name not in self.topics:
            self.topics[name] = _Topic(name, msgtype, offered, *message_definition(msgtype))

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Append one serialized (CDR) message received at ``log_time_ns``."""
        t = self.topics[topic]
        if not t.channel_id:
            self._register(t)
        w = self.file.writer
        w.add_message(t.channel_id, log_time_ns, data, log_time_ns)
        t.count += 1
        if self._file_t0 is None:
            self._file_t0 = log_time_ns
        if (self.max_file_size and w.end + len(w.chunk) >= self.max_file_size) or (
                self.max_duration_ns and log_time_ns - self._file_t0 >= self.max_duration_ns):
            self.split()

    def flush(self) -> None:
        """Finish the open chunk and flush it to disk (what survives a SIGKILL)."""
        if self.file is not None:
            self.file.writer.flush()

    def split(self) -> None:
        """Close the current file and continue in a new one; rewrite metadata.yaml."""
        self._file_t0 = None
        self._close_file()
        self._write_metadata()
        self._open_file()

    def close(self) -> Path:
        """Finish the last file and write metadata.yaml; return the bag directory."""
        if self.file is not None:
            self._close_file()
            self._write_metadata()
        return self.path

    def metadata(self) -> dict:
        """The bag's metadata as rosbag2 writes it (version 9), over the files closed."""
        starts = [f['starting_time']['nanoseconds_since_epoch'] for f in self.files]
        ends = [s + f['duration']['nanoseconds'] for s, f in zip(starts, self.files)]
        start = min(starts) if starts else 0
        return {
            'version': 9,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': max(ends, default=0) - start},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': sum(t.count for t in self.topics.values()),
            'topics_with_message_count': [
                {'topic_metadata': {'name': t.name, 'type': t.msgtype,
                                    'serialization_format': 'cdr',
                                    'offered_qos_profiles': dump_qos_v9(list(t.offered())),
                                    'type_description_hash': t.digest},
                 'message_count': t.count} for t in self.topics.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [f['path'] for f in self.files],
            'files': self.files,
            'custom_data': None,
            'ros_distro': ROS_DISTRO,
        }

    def _write_metadata(self) -> None:
        tmp = self.path / 'metadata.yaml.tmp'
        tmp.write_text(yaml.safe_dump({'rosbag2_bagfile_information': self.metadata()},
                                      sort_keys=False))
        tmp.replace(self.path / 'metadata.yaml')
