"""An MCAP file writer built for the logger's hot path (one pack and three appends a message).

Writes what rosbag2's MCAP storage writes: the magic and a Header; Schema and Channel
records in the data section (before the first message that needs them); Chunks (none, lz4
or zstd) each followed by its Message Index records; Metadata records (rosbag2's
``rosbag2`` record); then DataEnd, a Summary (schemas, channels, statistics, chunk and
metadata indexes) with its Summary Offsets, the Footer (with the
summary CRC) and the magic. Record layouts: the MCAP specification, https://mcap.dev/spec.
Readers: mcap's (seeking and streaming) and rosbags read these files (test_logger).

Why not mcap's own Writer: it builds a record object and makes ten small writes per
message, about 5 us; this writer packs one 31-byte record head instead, which is what
lets the logger record more than 50,000 messages per second.

Crash safety: ``flush()`` ends the open chunk and appends a provisional trailer (DataEnd,
a Footer without summary, the magic), so the file on disk is a complete MCAP up to the
last flush; the next write truncates the trailer away first.
"""
from __future__ import annotations

import struct
import zlib
from typing import BinaryIO

MAGIC = b'\x89MCAP0\r\n'
HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK, MESSAGE_INDEX, CHUNK_INDEX = \
    0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x08
STATISTICS, METADATA, METADATA_INDEX, SUMMARY_OFFSET, DATA_END = 0x0B, 0x0C, 0x0D, 0x0E, 0x0F
# DataEnd (crc 0) + Footer (no summary) + magic: what makes a flushed file complete
TRAILER = (struct.pack('<BQI', DATA_END, 4, 0) + struct.pack('<BQQQI', FOOTER, 20, 0, 0, 0)
           + MAGIC)
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')  # opcode, length, channel, sequence, log, publish
_NO_TIME = 2**64 - 1


def _str(s: str) -> bytes:
    b = s.encode()
    return struct.pack('<I', len(b)) + b


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack('<BQ', opcode, len(body)) + body


def _compressor(name: str):
    if name == 'none':
        return '', None
    if name == 'zstd':
        import zstandard
        return 'zstd', zstandard.ZstdCompressor().compress
    if name == 'lz4':
        import lz4.frame
        return 'lz4', lz4.frame.compress
    raise ValueError(f"compression must be 'none', 'zstd' or 'lz4', got {name!r}")


class McapFile:
    """Write one MCAP file: ``add_schema``, ``add_channel``, ``add_message``, ``flush``
    (a readable file on disk), ``finish`` (summary and footer; closes the file)."""

    def __init__(self, raw: BinaryIO, profile: str = 'ros2', library: str = 'emva_ros',
                 chunk_size: int = 1 << 20, compression: str = 'none') -> None:
        self.raw, self.end, self.sealed = raw, 0, False
        self.chunk_size = chunk_size
        self.compression, self._compress = _compressor(compression)
        self.schemas: dict[int, bytes] = {}
        self.channels: dict[int, bytes] = {}
        self.chunk_indexes: list[bytes] = []
        self.metadata_indexes: list[bytes] = []
        self.message_count, self.counts = 0, {}  # per channel, over the closed chunks
        self.t0, self.t1 = _NO_TIME, 0
        self._new_chunk()
        self._out(MAGIC + _record(HEADER, _str(profile) + _str(library)))

    # -- the stream ---------------------------------------------------------------------
    def _out(self, data: bytes) -> None:
        if self.sealed:
            self.raw.seek(self.end)
            self.raw.truncate()
            self.sealed = False
        self.raw.write(data)
        self.end += len(data)

    # -- records ------------------------------------------------------------------------
    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        """A schema (e.g. 'sensor_msgs/msg/JointState', 'ros2msg', its text); its id."""
        sid = len(self.schemas) + 1
        rec = _record(SCHEMA, struct.pack('<H', sid) + _str(name) + _str(encoding)
                      + struct.pack('<I', len(data)) + data)
        self.schemas[sid] = rec
        self._end_chunk()
        self._out(rec)
        return sid

    def add_channel(self, topic: str, message_encoding: str, schema_id: int,
                    metadata: dict[str, str]) -> int:
        """A channel (topic) of ``schema_id``; its id."""
        cid = len(self.channels) + 1
        meta = b''.join(_str(k) + _str(v) for k, v in metadata.items())
        rec = _record(CHANNEL, struct.pack('<HH', cid, schema_id) + _str(topic)
                      + _str(message_encoding) + struct.pack('<I', len(meta)) + meta)
        self.channels[cid] = rec
        self._end_chunk()
        self._out(rec)
        return cid

    def add_metadata(self, name: str, entries: dict[str, str]) -> None:
        """A Metadata record (e.g. rosbag2's 'rosbag2'), indexed in the summary."""
        body = b''.join(_str(k) + _str(v) for k, v in entries.items())
        rec = _record(METADATA, _str(name) + struct.pack('<I', len(body)) + body)
        self._end_chunk()
        start = self.end
        self._out(rec)
        self.metadata_indexes.append(_record(METADATA_INDEX, struct.pack(
            '<QQ', start, len(rec)) + _str(name)))

    def add_message(self, channel_id: int, log_time: int, data: bytes,
                    publish_time: int) -> None:
        """One message [times in ns] into the open chunk (the hot path)."""
        chunk = self.chunk
        index = self.index.get(channel_id)
        if index is None:
            index = self.index[channel_id] = []
        index.append(log_time)
        index.append(len(chunk))
        chunk += _MESSAGE_HEAD.pack(MESSAGE, 22 + len(data), channel_id, 0, log_time,
                                    publish_time)
        chunk += data
        if log_time < self.chunk_t0:
            self.chunk_t0 = log_time
        if log_time > self.chunk_t1:
            self.chunk_t1 = log_time
        if len(chunk) >= self.chunk_size:
            self._end_chunk()

    # -- chunks -------------------------------------------------------------------------
    def _new_chunk(self) -> None:
        self.chunk, self.index = bytearray(), {}
        self.chunk_t0, self.chunk_t1 = _NO_TIME, 0

    def _end_chunk(self) -> None:
        """Write the open chunk and its message indexes; remember its chunk index."""
        if not self.index:
            return
        data = bytes(self.chunk)
        packed = self._compress(data) if self._compress else data
        t0, t1 = self.chunk_t0, self.chunk_t1
        chunk = _record(CHUNK, struct.pack('<QQQI', t0, t1, len(data), zlib.crc32(data))
                        + _str(self.compression) + struct.pack('<Q', len(packed)) + packed)
        start = self.end
        self._out(chunk)
        offsets, indexes = [], []
        pos = self.end
        for cid, entries in self.index.items():
            n = len(entries) // 2
            rec = _record(MESSAGE_INDEX, struct.pack(f'<HI{2 * n}Q', cid, 16 * n, *entries))
            offsets.append(struct.pack('<HQ', cid, pos))
            indexes.append(rec)
            pos += len(rec)
            self.counts[cid] = self.counts.get(cid, 0) + n
            self.message_count += n
        self._out(b''.join(indexes))
        offsets_map = b''.join(offsets)
        self.chunk_indexes.append(_record(CHUNK_INDEX, struct.pack(
            '<QQQQI', t0, t1, start, len(chunk), len(offsets_map)) + offsets_map
            + struct.pack('<Q', pos - start - len(chunk)) + _str(self.compression)
            + struct.pack('<QQ', len(packed), len(data))))
        self.t0, self.t1 = min(self.t0, t0), max(self.t1, t1)
        self._new_chunk()

    # -- ends ---------------------------------------------------------------------------
    def end_chunk(self) -> None:
        """Write the open chunk now (its messages then count in ``message_count``)."""
        self._end_chunk()

    def flush(self) -> None:
        """End the open chunk; make the file on disk a complete MCAP (provisional)."""
        self._end_chunk()
        if not self.sealed:
            self.raw.write(TRAILER)
            self.sealed = True
        self.raw.flush()

    def finish(self) -> None:
        """DataEnd, summary, summary offsets, footer, magic; closes the file."""
        self._end_chunk()
        self._out(_record(DATA_END, struct.pack('<I', 0)))
        summary_start = self.end
        groups, offsets, pos = [], [], summary_start
        counts = b''.join(struct.pack('<HQ', c, n) for c, n in self.counts.items())
        stats = _record(STATISTICS, struct.pack(
            '<QHIIIIQQI', self.message_count, len(self.schemas), len(self.channels), 0,
            len(self.metadata_indexes), len(self.chunk_indexes),
            0 if self.message_count == 0 else self.t0, self.t1, len(counts)) + counts)
        for opcode, records in ((SCHEMA, list(self.schemas.values())),
                                (CHANNEL, list(self.channels.values())),
                                (STATISTICS, [stats]), (CHUNK_INDEX, self.chunk_indexes),
                                (METADATA_INDEX, self.metadata_indexes)):
            group = b''.join(records)
            if group:
                groups.append(group)
                offsets.append(_record(SUMMARY_OFFSET,
                                       struct.pack('<BQQ', opcode, pos, len(group))))
                pos += len(group)
        summary = b''.join(groups) + b''.join(offsets)
        footer_head = struct.pack('<BQQQ', FOOTER, 20, summary_start, pos)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._out(summary + footer_head + struct.pack('<I', crc) + MAGIC)
        self.raw.close()
