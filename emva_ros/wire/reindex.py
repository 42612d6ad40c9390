"""Rebuild a bag a crash left without its summary, footer or metadata.yaml.

As ``ros2 bag reindex`` does for rosbag2: every ``.mcap`` of the bag is read as a stream
(mcap's ``StreamReader``, which needs no summary) up to its last complete record; every
message of every complete chunk is kept, with its channel's topic, type and offered QoS,
and written again with ``BagWriter``, which gives each file its summary, footer and
rosbag2 record and the bag its ``metadata.yaml``. A chunk cut short by the crash is lost
(at most the messages since the last flush); nothing before it is.
"""
from __future__ import annotations

import shutil
import struct
from pathlib import Path
from typing import Iterator

import yaml
from rosbags.rosbag2.metadata import parse_qos

from emva_ros.wire.bag import BagError, BagWriter

__all__ = ['reindex', 'read_complete']


def read_complete(path: Path) -> Iterator[tuple[str, str, str, int, bytes]]:
    """(topic, type, offered QoS text, log time [ns], data) of each message of ``path``
    in file order, up to the first incomplete record."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str, str]] = {}
    with open(path, 'rb') as f:
        try:
            for rec in StreamReader(f, emit_chunks=False).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec.name
                elif isinstance(rec, Channel):
                    channels[rec.id] = (rec.topic, schemas.get(rec.schema_id, ''),
                                        rec.metadata.get('offered_qos_profiles', ''))
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    yield (*channels[rec.channel_id], rec.log_time, rec.data)
        except (McapError, EOFError, ValueError, OSError, struct.error):
            return  # the crash's cut: everything before it was yielded


def reindex(bag: str | Path, out: str | Path | None = None) -> Path:
    """Rebuild the bag directory ``bag`` (or the bag of one ``.mcap`` given alone: that
    file) into the new bag directory ``out``, or in place when ``out`` is None (the
    directory is replaced once the rebuilt one is complete); the rebuilt directory."""
    bag = Path(bag)
    files = [bag] if bag.is_file() else sorted(bag.glob('*.mcap'),
                                               key=lambda p: (len(p.stem), p.stem))
    if not files:
        raise BagError(f'{bag}: no .mcap files to reindex')
    home = bag.parent if bag.is_file() else bag  # the bag directory
    work = home.parent / f'.{home.name}.reindex' if out is None else None
    writer = BagWriter(work / home.name if work is not None else Path(out))
    for k, path in enumerate(files):
        if k:
            writer.split()
        for topic, msgtype, qos_text, t, data in read_complete(path):
            if topic not in writer.topics:
                offers = parse_qos(yaml.safe_load(qos_text) or []) if qos_text else []
                writer.add_topic(topic, msgtype, offers)
            writer.write(topic, t, data)
    writer.close()
    if work is None:
        return writer.path
    shutil.rmtree(home)
    writer.path.rename(home)
    work.rmdir()
    return home
