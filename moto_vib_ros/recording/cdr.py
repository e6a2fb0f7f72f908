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
from functools import cache

import numpy as np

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


class CdrError(ValueError):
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


def decode_scalars(msgtype: str, datas: list[bytes]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised :func:`decode_scalar` of many messages of one type: (stamps [s], values, ok mask).

    Messages of one length whose header layout agrees are read as one array; any other message is
    decoded one by one, and ``ok`` is False where its bytes are not the expected layout.
    """
    n = len(datas)
    stamps, values, ok = np.zeros(n), np.zeros(n), np.zeros(n, bool)
    by_len: dict[int, list[int]] = {}
    for i, d in enumerate(datas):
        by_len.setdefault(len(d), []).append(i)
    enc = np.frombuffer(ENCAPSULATION, np.uint8)
    for length, idx_list in by_len.items():
        idx = np.asarray(idx_list)
        fast = np.zeros(idx.size, bool)
        if length >= 16:
            rows = np.frombuffer(b"".join(datas[i] for i in idx_list), np.uint8).reshape(idx.size, length)
            n_str = rows[:, 12:16].copy().view("<u4")[:, 0]
            common = int(np.bincount(n_str).argmax()) if n_str.max() < 1 << 16 else int(n_str[0])
            start = _doubles_offset(common)
            if start + 8 * DOUBLES[msgtype] <= length:
                fast = np.all(rows[:, :4] == enc, axis=1) & (n_str == common)
                r = rows[fast]
                off = start + 8 * SCALAR_INDEX[msgtype]
                stamps[idx[fast]] = r[:, 4:8].copy().view("<i4")[:, 0] + r[:, 8:12].copy().view("<u4")[:, 0] * 1e-9
                values[idx[fast]] = r[:, off : off + 8].copy().view("<f8")[:, 0]
                ok[idx[fast]] = True
        for i in idx[~fast]:
            try:
                stamps[i], values[i] = decode_scalar(msgtype, datas[i])
                ok[i] = True
            except CdrError:
                pass
    return stamps, values, ok


def decode_vector3(msgtype: str, data: bytes) -> tuple[float, tuple[float, float, float]]:
    """(stamp [s], first three float64) of a PointStamped / Vector3Stamped."""
    stamp, start = _doubles_start(msgtype, data)
    return stamp, struct.unpack_from("<3d", data, start)
