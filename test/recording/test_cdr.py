"""The struct-packed CDR codecs against rosbags' serializer (a second, independent implementation)."""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.recording.bagio import TYPESTORE
from moto_vib_ros.recording.cdr import DOUBLES, CdrError, decode_scalar, decode_vector3, encode, encode_block
from moto_vib_ros.synthetic.sample_bags import message_for

from support.messages import encode_input, serialize

TY = TYPESTORE.types


def _header(ns: int, frame: str):
    return TY["std_msgs/msg/Header"](stamp=TY["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                     frame_id=frame)


def _vec(x, y, z):
    return TY["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


@pytest.mark.parametrize("frame", ["", "a", "seat", "head123", "synthetic_imu_seat", "x" * 13])
@pytest.mark.parametrize("ns", [0, 1_750_000_000_123_456_789, 5_000_000_001])
def test_encode_matches_rosbags(frame, ns):
    cases = {
        "geometry_msgs/msg/AccelStamped": (
            TY["geometry_msgs/msg/AccelStamped"](header=_header(ns, frame), accel=TY["geometry_msgs/msg/Accel"](
                linear=_vec(0.0, 0.0, -3.25), angular=_vec(0.0, 0.0, 0.0))), (0.0, 0.0, -3.25, 0.0, 0.0, 0.0)),
        "geometry_msgs/msg/WrenchStamped": (
            TY["geometry_msgs/msg/WrenchStamped"](header=_header(ns, frame), wrench=TY["geometry_msgs/msg/Wrench"](
                force=_vec(0.0, 0.0, 612.5), torque=_vec(0.0, 0.0, 0.0))), (0.0, 0.0, 612.5, 0.0, 0.0, 0.0)),
        "geometry_msgs/msg/Vector3Stamped": (
            TY["geometry_msgs/msg/Vector3Stamped"](header=_header(ns, frame), vector=_vec(0.1, 0.2, 0.3)),
            (0.1, 0.2, 0.3)),
        "geometry_msgs/msg/PointStamped": (
            TY["geometry_msgs/msg/PointStamped"](header=_header(ns, frame),
                                                 point=TY["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=3.0)),
            (1.0, 2.0, 3.0)),
    }
    for msgtype, (msg, doubles) in cases.items():
        assert encode(msgtype, frame, ns, doubles) == serialize(msg, msgtype), msgtype
        # the block encoder of the node's block path: the same bytes for each of several stamps
        stamps = np.array([ns, ns + 1, ns + 999_999_999, ns + 10**9])
        many = encode_block(msgtype, frame, stamps, np.tile(doubles, (4, 1)))
        assert many[0] == serialize(msg, msgtype)
        assert many == [encode(msgtype, frame, int(s), doubles) for s in stamps]


@pytest.mark.parametrize("topic", list(T.INPUT_TYPES))
@pytest.mark.parametrize("value", [0.0, -0.0123, 9.80665, 1234.5])
def test_decode_inputs_match_rosbags(topic, value):
    msgtype = T.INPUT_TYPES[topic]
    t = 1_750_000_012.25
    data = serialize(message_for(topic, t, value), msgtype)
    stamp, got = decode_scalar(msgtype, data)
    assert got == value
    assert stamp == pytest.approx(t, abs=1e-6)  # float64 seconds near 1.75e9 resolve ~0.2 us


def test_decode_vector3_and_accel():
    data = encode("geometry_msgs/msg/Vector3Stamped", "", 2_000_000_000, (0.5, 1.5, 2.5))
    assert decode_vector3("geometry_msgs/msg/Vector3Stamped", data) == (2.0, (0.5, 1.5, 2.5))
    data = encode("geometry_msgs/msg/AccelStamped", "head", 3_000_000_000, (0, 0, 7.5, 0, 0, 0))
    assert decode_scalar("geometry_msgs/msg/AccelStamped", data) == (3.0, 7.5)


def test_malformed_bytes_raise_cdr_error():
    good = serialize(message_for(T.IMU_SEAT, 1.0, 9.8), "sensor_msgs/msg/Imu")
    with pytest.raises(CdrError, match="too short"):
        decode_scalar("sensor_msgs/msg/Imu", good[:100])
    with pytest.raises(CdrError, match="shorter than a header"):
        decode_scalar("sensor_msgs/msg/Imu", b"\x00\x01")
    with pytest.raises(CdrError, match="not little-endian"):
        decode_scalar("sensor_msgs/msg/Imu", b"\x00\x00\x00\x00" + good[4:])


@pytest.mark.parametrize("topic", list(T.INPUT_TYPES))
def test_sample_bag_encoder_matches_rosbags(topic):
    """The bag writer's struct encoder gives the bytes rosbags serializes for the same message."""

    for t, value in ((1_750_000_012.25, 9.80665), (0.5, -0.0123)):
        assert encode_input(topic, t, value) == serialize(message_for(topic, t, value), T.INPUT_TYPES[topic])


def test_decode_scalars_equals_one_by_one_and_flags_bad_bytes():
    """The vectorised decoder gives decode_scalar's stamps and values; damaged messages are flagged."""
    from moto_vib_ros.recording.cdr import decode_scalars

    rng = np.random.default_rng(2)
    for topic in T.INPUT_TYPES:
        msgtype = T.INPUT_TYPES[topic]
        ts, vs = 1.7e9 + np.sort(rng.uniform(0, 100, 50)), rng.normal(size=50)
        datas = [encode_input(topic, t, v) for t, v in zip(ts, vs, strict=True)]
        datas.append(encode(msgtype, "another_frame", 5_000_000_001, (0.0,) * DOUBLES[msgtype]))  # other layout
        datas.append(datas[0][:20])  # truncated
        datas.append(b"\x00\x00\x00\x00" + datas[1][4:])  # big-endian flag
        stamps, values, ok = decode_scalars(msgtype, datas)
        assert ok.tolist() == [True] * 51 + [False, False]
        for i in range(51):
            assert (stamps[i], values[i]) == decode_scalar(msgtype, datas[i])


def test_decode_doubles_equals_rosbags_field_by_field_and_flags_bad_bytes():
    """Every float64 field of an Imu / WrenchStamped, decoded as arrays, against rosbags' deserializer (a second
    implementation) read field by field; messages of another frame length are read one by one, bad ones flagged."""
    from moto_vib_ros.recording.cdr import decode_doubles

    rng = np.random.default_rng(7)
    for msgtype in ("sensor_msgs/msg/Imu", "geometry_msgs/msg/WrenchStamped", "geometry_msgs/msg/PointStamped"):
        width = DOUBLES[msgtype]
        rows = rng.normal(size=(40, width))
        stamps_ns = 1_750_000_000_000_000_000 + np.sort(rng.integers(0, 10**11, 40))
        datas = [encode(msgtype, "imu_seat" if i % 7 else "another_frame", int(ns), tuple(r))
                 for i, (ns, r) in enumerate(zip(stamps_ns, rows, strict=True))]
        datas += [datas[0][:20], b"\x00\x00\x00\x00" + datas[1][4:]]  # truncated; big-endian flag
        stamps, doubles, ok = decode_doubles(msgtype, datas)
        assert ok.tolist() == [True] * 40 + [False, False]
        for i in range(40):
            msg = TYPESTORE.deserialize_cdr(datas[i], msgtype)
            assert stamps[i] == msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            assert np.array_equal(doubles[i], rows[i])
        if msgtype == "sensor_msgs/msg/Imu":
            last = TYPESTORE.deserialize_cdr(datas[39], msgtype)
            assert doubles[39, 4 + 9 + 3 + 9 + 2] == last.linear_acceleration.z
            assert np.array_equal(doubles[39, 4:13], last.orientation_covariance)
