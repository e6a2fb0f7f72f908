"""Fast CDR (XCDR1, little-endian) encode/decode for the node's fixed-layout hot-path messages.

The node handles every sample of streams up to 5 kHz; building and serializing an rclpy message
costs tens of microseconds, a precompiled ``struct`` a few. Only messages whose layout is a
``std_msgs/Header`` followed by a fixed run of float64 are handled; everything else goes through
the type support. Tests check every encoder and decoder against ``rosbags`` and ``rclpy``.

Layout: 4-byte encapsulation ``00 01 00 00``; ``stamp.sec`` int32, ``stamp.nanosec`` uint32,
``frame_id`` (uint32 length incl. NUL, bytes, NUL); float64 fields aligned to 8 bytes from the end
of the encapsulation header.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from functools import cache

import numpy as np

from moto_vib_ros.errors import MotoVibError

ENCAPSULATION = b"\x00\x01\x00\x00"

# Number of float64 after the header, and the index of the contract's scalar among them.
DOUBLES = {
    "geometry_msgs/msg/PointStamped": 3,
    "geometry_msgs/msg/Vector3Stamped": 3,
    "geometry_msgs/msg/AccelStamped": 6,
    "geometry_msgs/msg/WrenchStamped": 6,
    "geometry_msgs/msg/TwistStamped": 6,
    "sensor_msgs/msg/Imu": 4 + 9 + 3 + 9 + 3 + 9,
}
SCALAR_INDEX = {
    "geometry_msgs/msg/PointStamped": 2,  # point.z
    "geometry_msgs/msg/WrenchStamped": 2,  # wrench.force.z
    "geometry_msgs/msg/TwistStamped": 0,  # twist.linear.x
    "sensor_msgs/msg/Imu": 4 + 9 + 3 + 9 + 2,  # linear_acceleration.z
    "geometry_msgs/msg/AccelStamped": 2,  # accel.linear.z (the node's predictions and residuals)
}


class CdrError(MotoVibError):
    """Bytes that are not the expected message layout."""


@cache
def _encoder(msgtype: str, frame: str) -> tuple[struct.Struct, int]:
    name = frame.encode()
    n_str = len(name) + 1
    used = 4 + 4 + 4 + n_str
    pad = (-used) % 8
    return struct.Struct(f"<4siiI{n_str}s{pad}x{DOUBLES[msgtype]}d"), n_str


def encode(msgtype: str, frame: str, stamp_ns: int, doubles: tuple[float, ...]) -> bytes:
    """CDR bytes of a header + float64 message (``doubles`` in field order)."""
    st, _ = _encoder(msgtype, frame)
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return st.pack(ENCAPSULATION, sec, nsec, len(frame) + 1, frame.encode() + b"\x00", *doubles)


def encode_rows(msgtype: str, frame: str, stamps_ns: np.ndarray, doubles: np.ndarray) -> np.ndarray:
    """:func:`encode` for many messages of one type and frame, as rows of an (n, size) uint8 array: one row
    of ``doubles`` (n, fields) per stamp [ns]."""
    st, n_str = _encoder(msgtype, frame)
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
    n, size = stamps_ns.size, st.size
    rows = np.empty((n, size), np.uint8)
    rows[:] = np.frombuffer(encode(msgtype, frame, 0, (0.0,) * DOUBLES[msgtype]), np.uint8)
    sec, nsec = np.divmod(stamps_ns, 1_000_000_000)
    rows[:, 4:8] = sec.astype("<i4").view(np.uint8).reshape(n, 4)
    rows[:, 8:12] = nsec.astype("<u4").view(np.uint8).reshape(n, 4)
    start = _doubles_offset(n_str)
    rows[:, start:] = np.ascontiguousarray(doubles, dtype="<f8").view(np.uint8).reshape(n, size - start)
    return rows


def encode_block(msgtype: str, frame: str, stamps_ns: np.ndarray, doubles: np.ndarray) -> list[bytes]:
    """:func:`encode_rows` as one ``bytes`` per message."""
    rows = encode_rows(msgtype, frame, stamps_ns, doubles)
    size, flat = rows.shape[1], rows.tobytes()
    return [flat[k : k + size] for k in range(0, rows.size, size)]


_HEAD = struct.Struct("<4siII")


def _doubles_offset(n_str: int) -> int:
    """Byte offset of the first float64 after a header whose ``frame_id`` takes ``n_str`` bytes."""
    used = 16 + n_str - 4  # alignment counts from the end of the encapsulation header
    return 4 + used + ((-used) % 8)


def _doubles_start(msgtype: str, data: bytes) -> tuple[float, int]:
    if len(data) < 16:
        raise CdrError(f"{msgtype}: {len(data)} bytes is shorter than a header")
    enc, sec, nsec, n_str = _HEAD.unpack_from(data)
    if enc != ENCAPSULATION:
        raise CdrError(f"{msgtype}: encapsulation {enc!r} is not little-endian CDR")
    start = _doubles_offset(n_str)
    if start + 8 * DOUBLES[msgtype] > len(data):
        raise CdrError(f"{msgtype}: {len(data)} bytes is too short for its fields")
    return sec + nsec * 1e-9, start


def header_stamp_ns(data: bytes) -> int:
    """``header.stamp`` [ns] of little-endian CDR bytes that start with a std_msgs/Header; 0 otherwise."""
    if len(data) < _HEAD.size:
        return 0
    enc, sec, nsec, _ = _HEAD.unpack_from(data)
    return max(sec * 1_000_000_000 + nsec, 0) if enc == ENCAPSULATION else 0


def decode_scalar(msgtype: str, data: bytes) -> tuple[float, float]:
    """(stamp [s], the contract scalar) from CDR bytes of an input or prediction message."""
    stamp, start = _doubles_start(msgtype, data)
    (value,) = struct.unpack_from("<d", data, start + 8 * SCALAR_INDEX[msgtype])
    return stamp, value


def field_at(buf: np.ndarray, dtype: str, positions: np.ndarray) -> np.ndarray:
    """The ``dtype`` values that start at byte ``positions`` of the uint8 array ``buf`` (unaligned reads
    through a view whose stride is one byte: a single gather, no index array per byte)."""
    dt = np.dtype(dtype)
    view = np.ndarray((buf.size - dt.itemsize + 1,), dt, buffer=buf, strides=(1,))
    return view[positions]


_ENCAPSULATION_U32 = int(np.frombuffer(ENCAPSULATION, "<u4")[0])


def _plain(buf: np.ndarray, starts: np.ndarray, length: int, width: int) -> tuple[np.ndarray, int]:
    """``(plain, first)``: which messages of one ``length`` at byte ``starts`` of ``buf`` are the plain layout
    (little-endian, the commonest frame, ``width`` float64 fitting), and the byte offset of their first
    float64."""
    n = starts.size
    if length < 16 or n == 0:
        return np.zeros(n, bool), 0
    n_str = field_at(buf, "<u4", starts + 12)
    common = int(np.bincount(n_str).argmax()) if n_str.max() < 1 << 16 else int(n_str[0])
    first = _doubles_offset(common)
    if first + 8 * width > length:
        return np.zeros(n, bool), 0
    return (field_at(buf, "<u4", starts) == _ENCAPSULATION_U32) & (n_str == common), first


def _stamps_at(buf: np.ndarray, starts: np.ndarray) -> np.ndarray:
    return field_at(buf, "<i4", starts + 4) + field_at(buf, "<u4", starts + 8) * 1e-9


def _by_length(datas: list[bytes]) -> Iterator[tuple[np.ndarray, np.ndarray, int]]:
    """``(indices, bytes joined, length)`` of each group of ``datas`` of one length."""
    by_len: dict[int, list[int]] = {}
    for i, d in enumerate(datas):
        by_len.setdefault(len(d), []).append(i)
    for length, idx_list in by_len.items():
        yield np.asarray(idx_list), np.frombuffer(b"".join(datas[i] for i in idx_list), np.uint8), length


def decode_at(msgtype: str, buf: np.ndarray, starts: np.ndarray, length: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(stamps [s], values, ok) of the messages of one ``length`` that start at byte offsets ``starts`` of
    the uint8 array ``buf``, read in place (only their header and value fields); ``ok`` is False where a
    message is not the plain layout (those are left to :func:`decode_scalar`)."""
    n = starts.size
    stamps, values = np.zeros(n), np.zeros(n)
    fast, first = _plain(buf, starts, length, DOUBLES[msgtype])
    if fast.any():  # (a buffer shorter than a field has no view to read it through)
        s = starts[fast]
        stamps[fast] = _stamps_at(buf, s)
        values[fast] = field_at(buf, "<f8", s + first + 8 * SCALAR_INDEX[msgtype])
    return stamps, values, fast


def decode_scalars(msgtype: str, datas: list[bytes]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised :func:`decode_scalar` of many messages of one type: (stamps [s], values, ok mask).

    Messages of one length whose header layout agrees are read as one array; any other message is
    decoded one by one, and ``ok`` is False where its bytes are not the expected layout.
    """
    n = len(datas)
    stamps, values, ok = np.zeros(n), np.zeros(n), np.zeros(n, bool)
    for idx, flat, length in _by_length(datas):
        t, v, fast = decode_at(msgtype, flat, np.arange(idx.size) * length, length)
        stamps[idx[fast]], values[idx[fast]], ok[idx[fast]] = t[fast], v[fast], True
        for i in idx[~fast]:
            try:
                stamps[i], values[i] = decode_scalar(msgtype, datas[i])
                ok[i] = True
            except CdrError:
                pass
    return stamps, values, ok


def decode_doubles(msgtype: str, datas: list[bytes]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every float64 field of many header + float64 messages of one type, in field order: ``(stamps [s],
    doubles (n, DOUBLES[msgtype]), ok)``. As :func:`decode_scalars`: messages of one length and frame read
    as one array, any other one by one, ``ok`` False where the bytes are not the layout."""
    n, width = len(datas), DOUBLES[msgtype]
    stamps, doubles, ok = np.zeros(n), np.zeros((n, width)), np.zeros(n, bool)
    for idx, buf, length in _by_length(datas):
        starts = np.arange(idx.size) * length
        fast, first = _plain(buf, starts, length, width)
        if fast.any():
            s = starts[fast]
            stamps[idx[fast]] = _stamps_at(buf, s)
            doubles[idx[fast]] = field_at(buf, "<f8", s[:, None] + first + 8 * np.arange(width))
            ok[idx[fast]] = True
        for i in idx[~fast]:
            try:
                stamps[i], start = _doubles_start(msgtype, datas[i])
            except CdrError:
                continue
            doubles[i] = struct.unpack_from(f"<{width}d", datas[i], start)
            ok[i] = True
    return stamps, doubles, ok


def decode_vector3(msgtype: str, data: bytes) -> tuple[float, tuple[float, float, float]]:
    """(stamp [s], first three float64) of a PointStamped / Vector3Stamped."""
    stamp, start = _doubles_start(msgtype, data)
    return stamp, struct.unpack_from("<3d", data, start)
