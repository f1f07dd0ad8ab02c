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
from dataclasses import dataclass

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


_F64_MESSAGE = np.dtype([('encapsulation', '<u4'), ('data', '<f8')])
"""A little-endian Float64 of 12 bytes, as numpy reads it."""


def float64_values(datas: list[bytes | memoryview]) -> np.ndarray:
    """``data`` of many little-endian Float64 messages (each at least 12 bytes, starting with
    :data:`LITTLE_ENDIAN`), as :func:`float64` reads each: at once where all are 12 bytes long."""
    if datas and all(len(d) == 12 for d in datas):
        return np.frombuffer(b''.join(datas), dtype=_F64_MESSAGE)['data'].copy()
    return np.array([_F64.unpack_from(d, 4)[0] for d in datas], dtype=np.float64)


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


def _joint_state_parts(data: bytes) -> tuple[int, str, list[str], list[tuple[int, int]]] | None:
    """``(stamp [ns], frame_id, names, [(offset, count)] of position, velocity, effort)``, or None."""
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
        arrays.append((at, n))
        at += 8 * n
    return stamp, frame, names, arrays


def joint_state(data: bytes | memoryview) -> tuple[int, str, list[str], np.ndarray, np.ndarray,
                                                   np.ndarray] | None:
    """``(stamp [ns], frame_id, names, position, velocity, effort)`` of a JointState, or None."""
    try:
        data = bytes(data)
        parts = _joint_state_parts(data)
        if parts is None:
            return None
        stamp, frame, names, arrays = parts
        position, velocity, effort = (np.frombuffer(data, dtype='<f8', count=n, offset=at) for at, n in arrays)
        return stamp, frame, names, position, velocity, effort
    except (ValueError, struct.error, UnicodeDecodeError):
        return None


# -- many messages of one layout at once ------------------------------------------------------

@dataclass(frozen=True)
class FixedLayout:
    """Where the numbers of a message are, for the messages laid out byte for byte as one
    template but for those numbers (the same names, frame and lengths: a node's outputs).

    Attributes:
        template: The first message's bytes.
        stamp_at: Offset of the header stamp (int32 sec, uint32 nanosec), or -1 for none.
        fields: (offset, count) of each float64 array read, in order.
        variable: Bytes that may differ from the template: the stamp, the fields and any other
            number array of the message.
        time_at: Offset of a second time (TimeReference's ``time_ref``), or -1.
    """

    template: bytes
    stamp_at: int
    fields: tuple[tuple[int, int], ...]
    variable: np.ndarray
    time_at: int = -1

    def matrix(self, datas: list[bytes]) -> np.ndarray | None:
        """The messages as rows of an (n, length) uint8 array, or None when one of them differs
        from the template outside the numbers (then each is read as it comes)."""
        size = len(self.template)
        if any(len(d) != size for d in datas):
            return None
        rows = np.frombuffer(b''.join(datas), dtype=np.uint8).reshape(len(datas), size)
        fixed = ~self.variable
        if not np.array_equal(rows[:, fixed], np.broadcast_to(np.frombuffer(self.template, dtype=np.uint8)[fixed],
                                                              (len(datas), int(fixed.sum())))):
            return None
        return rows

    def stamps(self, rows: np.ndarray) -> np.ndarray:
        """The header stamps of the rows [ns] (as :func:`joint_state` reads one)."""
        return _times(rows, self.stamp_at)

    def times(self, rows: np.ndarray) -> np.ndarray:
        """The second time of the rows [ns] (``time_ref``, as :func:`time_reference` reads it)."""
        return _times(rows, self.time_at)

    def field(self, rows: np.ndarray, k: int) -> np.ndarray:
        """Field ``k`` of the rows: an (n, count) float64 array."""
        at, count = self.fields[k]
        return np.ascontiguousarray(rows[:, at:at + 8 * count]).view('<f8').reshape(rows.shape[0], count)


def _times(rows: np.ndarray, at: int) -> np.ndarray:
    """int32 sec and uint32 nanosec at ``at`` of every row, as ns."""
    sec = np.ascontiguousarray(rows[:, at:at + 4]).view('<i4').ravel().astype(np.int64)
    nsec = np.ascontiguousarray(rows[:, at + 4:at + 8]).view('<u4').ravel().astype(np.int64)
    return sec * NS_PER_S + nsec


def _variable(size: int, ranges: list[tuple[int, int]]) -> np.ndarray:
    mask = np.zeros(size, dtype=bool)
    for start, stop in ranges:
        mask[start:stop] = True
    return mask


def float64_layout(data: bytes | memoryview) -> FixedLayout | None:
    """The layout of a Float64 like this one (``data`` read as :func:`float64` reads it), or None."""
    data = bytes(data)
    if float64(data) is None:
        return None
    return FixedLayout(data, -1, ((4, 1),), _variable(len(data), [(4, 12)]))


def time_reference_layout(data: bytes | memoryview) -> FixedLayout | None:
    """The layout of a TimeReference like this one: its stamp and ``time_ref``
    (:meth:`FixedLayout.times`), as :func:`time_reference` reads them; or None."""
    data = bytes(data)
    if time_reference(data) is None:
        return None
    _, _, at = _header(data)
    at += -(at - 4) % 4
    return FixedLayout(data, 4, (), _variable(len(data), [(4, 12), (at, at + 8)]), time_at=at)


def joint_state_layout(data: bytes | memoryview) -> FixedLayout | None:
    """The layout of a JointState like this one: its stamp and its position, velocity and
    effort arrays (fields 0, 1, 2), as :func:`joint_state` reads them; or None."""
    data = bytes(data)
    if joint_state(data) is None:
        return None
    _, _, _, fields = _joint_state_parts(data)
    return FixedLayout(data, 4, tuple(fields), _variable(len(data), [(4, 12)] + [(a, a + 8 * n) for a, n in fields]))
