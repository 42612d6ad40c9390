"""The loop's messages on the wire (CDR, little-endian), without rclpy message objects.

sensor_msgs/JointState (decoded and encoded) and std_msgs/Float64MultiArray (encoded).

The 10 kHz loop's messages are JointStates. Turning one into a Python message object and
back costs rclpy about 10 us per delivery, more than the node's own work, so the loop
nodes subscribe with ``raw=True`` and decode here, and publish bytes encoded here (rclpy
publishes ``bytes`` as they are). Any other subscriber sees ordinary JointStates.

Layout (plain CDR as ROS 2 sends it: a 4-byte encapsulation header, then each field aligned
to its own size from the end of that header): header.stamp (int32 sec, uint32 nanosec),
header.frame_id (string: uint32 length with the NUL, bytes, NUL), name (uint32 count,
strings), position, velocity, effort (uint32 count, then float64s aligned to 8).
"""
from __future__ import annotations

import struct
from typing import NamedTuple, Sequence

_LE = b'\x00\x01\x00\x00'  # CDR little-endian, no options
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')


class Joints(NamedTuple):
    """The numeric content of a JointState: stamp [ns] and its three arrays."""

    stamp_ns: int
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


def _pad(offset: int, size: int) -> int:
    """``offset`` (from the start of the message) aligned for a ``size``-byte field; the
    alignment counts from the end of the 4-byte encapsulation header."""
    return 4 + (-(-(offset - 4) // size) * size)


def _skip_string(data: bytes, o: int) -> int:
    o = _pad(o, 4)
    return o + 4 + _U32.unpack_from(data, o)[0]


def _doubles(data: bytes, o: int) -> tuple[tuple[float, ...], int]:
    o = _pad(o, 4)
    n = _U32.unpack_from(data, o)[0]
    o += 4
    if n == 0:
        return (), o
    o = _pad(o, 8)
    return struct.unpack_from(f'<{n}d', data, o), o + 8 * n


def leading_time_ns(data: bytes) -> int:
    """The time a serialized message starts with [ns]: a std_msgs/Header's stamp, or a
    Clock's value (int32 sec, uint32 nanosec right after the encapsulation header)."""
    sec, nsec = struct.unpack_from('<iI' if data[1] & 1 else '>iI', data, 4)
    return sec * 1_000_000_000 + nsec


def decode_joint_state(data: bytes) -> Joints:
    """Stamp and arrays of a serialized JointState (names are skipped: each topic's name
    order is fixed and documented in msg_docs)."""
    if data[:2] != _LE[:2]:
        raise ValueError(f'not a little-endian CDR message: header {bytes(data[:4])!r}')
    o = _skip_string(data, 12)  # frame_id
    o = _pad(o, 4)
    count = _U32.unpack_from(data, o)[0]
    o += 4
    for _ in range(count):
        o = _skip_string(data, o)
    position, o = _doubles(data, o)
    velocity, o = _doubles(data, o)
    effort, o = _doubles(data, o)
    return Joints(leading_time_ns(data), position, velocity, effort)


def _string(s: str, o: int) -> tuple[bytes, int]:
    b = s.encode() + b'\x00'
    pad = _pad(o, 4) - o
    return b'\x00' * pad + _U32.pack(len(b)) + b, o + pad + 4 + len(b)


class JointStateEncoder:
    """Serialize JointStates with fixed ``names`` (and frame_id); only the stamp and the
    arrays change from message to message."""

    def __init__(self, names: Sequence[str], frame_id: str = '') -> None:
        frame, o = _string(frame_id, 12)  # after encapsulation + stamp
        parts = [frame]
        pad = _pad(o, 4) - o
        parts.append(b'\x00' * pad + _U32.pack(len(names)))
        o += pad + 4
        for name in names:
            b, o = _string(name, o)
            parts.append(b)
        self._prefix, self._end = b''.join(parts), o

    def encode(self, stamp_ns: int, position: Sequence[float] = (),
               velocity: Sequence[float] = (), effort: Sequence[float] = ()) -> bytes:
        """The serialized message, ready for ``publisher.publish``."""
        sec, nsec = divmod(stamp_ns, 1_000_000_000)
        out = [_LE, _STAMP.pack(sec, nsec), self._prefix]
        o = self._end
        for values in (position, velocity, effort):
            pad = _pad(o, 4) - o
            n = len(values)
            o += pad + 4
            head = b'\x00' * pad + _U32.pack(n)
            if n:
                pad8 = _pad(o, 8) - o
                head += b'\x00' * pad8
                o += pad8 + 8 * n
                out.append(head + struct.pack(f'<{n}d', *values))
            else:
                out.append(head)
        return b''.join(out)


class Float64ArrayEncoder:
    """Serialize std_msgs/Float64MultiArray with one fixed dimension (``label``, ``size``
    = ``stride`` = the data length) and data_offset 0; only the data changes."""

    def __init__(self, label: str, size: int) -> None:
        head, o = _U32.pack(1), 8  # one MultiArrayDimension
        b, o = _string(label, o)
        pad = _pad(o, 4) - o
        self._head = _LE + head + b + b'\x00' * pad + struct.pack('<IIII', size, size, 0, size)
        o += pad + 16
        self._pad8 = b'\x00' * (_pad(o, 8) - o)
        self._data = struct.Struct(f'<{size}d')

    def encode(self, data: Sequence[float]) -> bytes:
        """The serialized message (``len(data)`` must be the size given)."""
        return self._head + self._pad8 + self._data.pack(*data)
