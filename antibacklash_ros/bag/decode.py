"""Reading the few numbers the bag tools need straight from the CDR bytes.

``rosbags`` builds a full message object per message, which costs more than the rest
of a replay or a comparison. The twin's outputs and commands are simple: these
functions read a ``std_msgs/Float64``, a ``sensor_msgs/TimeReference`` and the names,
stamp and positions of a ``sensor_msgs/JointState`` from little-endian XCDR1 (what
every ROS 2 middleware writes), and return None for anything else (big-endian, short
or odd data), in which case the caller falls back to ``rosbags``.
"""

from __future__ import annotations

import struct

import numpy as np

_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
_F64 = struct.Struct('<d')
LITTLE_ENDIAN = b'\x00\x01'
"""The first two bytes of a little-endian XCDR1 message (its encapsulation)."""
_LE = LITTLE_ENDIAN
NS_PER_S = 1_000_000_000


def float64(data: bytes | memoryview) -> float | None:
    """``data`` of a Float64, or None."""
    if len(data) < 12 or bytes(data[:2]) != _LE:
        return None
    return _F64.unpack_from(data, 4)[0]


def _string(data: bytes, at: int) -> tuple[str, int]:
    at += -(at - 4) % 4
    (n,) = _U32.unpack_from(data, at)
    at += 4
    if n == 0 or at + n > len(data):
        raise ValueError('bad string')
    return data[at:at + n - 1].decode('utf-8'), at + n


def _header(data: bytes) -> tuple[int, str, int]:
    sec, nsec = _STAMP.unpack_from(data, 4)
    frame, at = _string(data, 12)
    return sec * NS_PER_S + nsec, frame, at


def time_reference(data: bytes | memoryview) -> tuple[int, int] | None:
    """``(header.stamp, time_ref)`` of a TimeReference [ns], or None."""
    try:
        data = bytes(data)
        if data[:2] != _LE:
            return None
        stamp, _, at = _header(data)
        at += -(at - 4) % 4
        sec, nsec = _STAMP.unpack_from(data, at)
        return stamp, sec * NS_PER_S + nsec
    except (ValueError, struct.error, UnicodeDecodeError):
        return None


def joint_state(data: bytes | memoryview) -> tuple[int, str, list[str], np.ndarray, np.ndarray,
                                                   np.ndarray] | None:
    """``(stamp [ns], frame_id, names, position, velocity, effort)`` of a JointState, or None."""
    try:
        data = bytes(data)
        if data[:2] != _LE:
            return None
        stamp, frame, at = _header(data)
        at += -(at - 4) % 4
        (count,) = _U32.unpack_from(data, at)
        at += 4
        names = []
        for _ in range(count):
            name, at = _string(data, at)
            names.append(name)
        arrays = []
        for _ in range(3):
            at += -(at - 4) % 4
            (n,) = _U32.unpack_from(data, at)
            at += 4
            if n:
                at += -(at - 4) % 8
            if at + 8 * n > len(data):
                return None
            arrays.append(np.frombuffer(data, dtype='<f8', count=n, offset=at))
            at += 8 * n
        return stamp, frame, names, arrays[0], arrays[1], arrays[2]
    except (ValueError, struct.error, UnicodeDecodeError):
        return None
