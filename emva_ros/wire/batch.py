"""emva/batch: a millisecond of the loop's per-period messages in one, for the logger.

At 10 kHz the plant and controller produce four messages a period (state, sensors,
forces, command). Delivering each to the logger costs the loop a few microseconds per
message; instead the plant gathers the serialized messages of each ``clock_period`` and
publishes them as one ``std_msgs/msg/UInt8MultiArray``, and the logger writes each entry
into the bag as the message it carries, under its own topic and log time. The entries are
the very bytes published (or that would be) on the per-period topics, so a bag recorded
from batches holds the same messages, byte for byte, as one recorded per period.

Layout (msg_docs/batch.md): ``layout.dim[i].label`` is the absolute name of topic ``i``,
``dim[i].size`` the number of its entries in this batch, ``stride`` 0, ``data_offset``
0. ``data`` is the entries back to back, in the order they were produced, each a 14-byte
little-endian head (uint16 topic index, int64 log time [ns], uint32 length) and then that
many bytes: one serialized (CDR) message of that topic. A batch delivered across
processes may end in up to 3 bytes of padding (DDS pads a serialized payload to a
multiple of 4 and says so in the encapsulation options); they follow the entries.
"""
from __future__ import annotations

import struct
from typing import Iterator, Sequence

_LE = b'\x00\x01\x00\x00'  # CDR little-endian
_U32 = struct.Struct('<I')
_ENTRY = struct.Struct('<HqI')
_DIM_TAIL = struct.Struct('<II')


def _cdr_string(s: str) -> bytes:
    """A CDR string at a 4-aligned offset: uint32 length with the NUL, bytes, NUL, then
    padding to the next 4 (the next field here is a uint32)."""
    b = s.encode() + b'\x00'
    return _U32.pack(len(b)) + b + b'\x00' * (-len(b) % 4)


class BatchEncoder:
    """Gathers serialized messages of fixed ``topics`` (absolute names) and encodes them
    as one UInt8MultiArray (see the module's layout)."""

    def __init__(self, topics: Sequence[str]) -> None:
        self.topics = tuple(topics)
        self.index = {t: i for i, t in enumerate(self.topics)}
        self._labels = [_cdr_string(t) for t in self.topics]
        self._parts: list[bytes] = []
        self._counts = [0] * len(self.topics)
        self.size = 0  # bytes of entries gathered

    def __len__(self) -> int:
        return sum(self._counts)

    def add(self, topic: int, log_time_ns: int, data: bytes) -> None:
        """One serialized message of topic number ``topic`` logged at ``log_time_ns``."""
        self._parts.append(_ENTRY.pack(topic, log_time_ns, len(data)))
        self._parts.append(data)
        self._counts[topic] += 1
        self.size += _ENTRY.size + len(data)

    def take(self) -> bytes:
        """The serialized batch of what was gathered; starts a new one."""
        dims = b''.join(label + _DIM_TAIL.pack(n, 0)
                        for label, n in zip(self._labels, self._counts))
        head = _LE + _U32.pack(len(self.topics)) + dims + _U32.pack(0) + _U32.pack(self.size)
        out = head + b''.join(self._parts)
        self._parts, self._counts, self.size = [], [0] * len(self.topics), 0
        return out


def decode_batch(data: bytes) -> Iterator[tuple[str, int, bytes]]:
    """(topic, log time [ns], serialized message) of each entry of a serialized batch;
    ValueError if it is not one."""
    if bytes(data[:2]) != _LE[:2]:
        raise ValueError(f'emva/batch: not a little-endian CDR message ({bytes(data[:4])!r})')
    try:
        (n,), o = _U32.unpack_from(data, 4), 8
        topics = []
        for _ in range(n):
            (length,) = _U32.unpack_from(data, o)
            topics.append(bytes(data[o + 4:o + 3 + length]).decode())
            o += 4 + length + (-length % 4) + _DIM_TAIL.size
        (size,) = _U32.unpack_from(data, o + 4)  # after data_offset
        o += 8
        end = o + size
        if not 0 <= len(data) - end <= 3:  # DDS may pad a payload to a multiple of 4
            raise ValueError(f'emva/batch: {size} bytes of entries declared, '
                             f'{len(data) - o} present')
        view = memoryview(data)
        while o < end:
            topic, t, length = _ENTRY.unpack_from(data, o)
            o += _ENTRY.size
            yield topics[topic], t, bytes(view[o:o + length])
            o += length
    except (struct.error, IndexError, UnicodeDecodeError) as exc:
        raise ValueError(f'emva/batch: malformed ({exc})') from None
