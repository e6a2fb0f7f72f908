"""The MCAP chunk reader (recording/fast_reader.py) against rosbags' per-message path, on the bundled
SYNTHETIC sample re-encoded with each chunk compression; files it does not take go the rosbags way."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.writer import CompressionType, IndexType, Writer

from moto_vib_ros import topics as T
from moto_vib_ros.model import package_share
from moto_vib_ros.recording.bagio import BagRecorder, bag_files, read_raw
from moto_vib_ros.recording.cdr import encode
from moto_vib_ros.recording.dataset import Ride, _read_fast, _read_per_message, load_bag
from moto_vib_ros.recording.fast_reader import FastReadUnsupportedError, read_arrays

NATIVE = package_share() / "bags" / "iso8608_class_c"
EXPOSURE = T.EXPOSURE_TOPICS["measured"]  # a Vector3Stamped the node publishes: read as a 3-vector


def _reencoded(tmp_path, compression, extra_vectors=True):
    bag = tmp_path / f"ride_{compression}"
    with BagRecorder(bag, split_duration_s=30.0, flush_period_s=1e9, compression=compression) as rec:
        seen = set()
        for k, (topic, msgtype, t_ns, data) in enumerate(read_raw(NATIVE)):
            if topic not in seen:
                rec.add_topic(topic, msgtype)
                seen.add(topic)
            rec.write(topic, t_ns, data)
            if extra_vectors and k % 500 == 0:
                if EXPOSURE not in seen:
                    rec.add_topic(EXPOSURE, "geometry_msgs/msg/Vector3Stamped")
                    seen.add(EXPOSURE)
                rec.write(EXPOSURE, t_ns, encode("geometry_msgs/msg/Vector3Stamped", "x", t_ns, (k, 2.0 * k, 0.5)))
    return bag


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_chunks_decode_to_what_rosbags_reads_message_by_message(tmp_path, compression):
    bag = _reencoded(tmp_path, compression)
    assert len(bag_files(bag)[0]) >= 3  # split files, read in order
    fast_ride, slow_ride = Ride(str(bag)), Ride(str(bag))
    fast, slow = _read_fast(bag, None, fast_ride), _read_per_message(bag, None, slow_ride)
    assert fast is not None and set(fast) == set(slow) == {T.ROAD_FRONT, T.IMU_SEAT, T.IMU_HEAD, T.SEAT_FORCE, T.SPEED}
    for topic, (msgtype, *arrays) in slow.items():
        assert fast[topic][0] == msgtype
        for a, b in zip(fast[topic][1:], arrays, strict=True):
            np.testing.assert_array_equal(a, b)  # stamps, values, ok and log times exactly
    for ride in (fast_ride, slow_ride):
        _, v = ride.vector3[EXPOSURE]
        np.testing.assert_array_equal(v[:, 1], 2.0 * v[:, 0])
    np.testing.assert_array_equal(fast_ride.vector3[EXPOSURE][1], slow_ride.vector3[EXPOSURE][1])


def test_a_file_without_message_index_is_read_by_rosbags(tmp_path):
    path = tmp_path / "no_index.mcap"
    with path.open("wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD, index_types=IndexType.NONE)
        w.start(profile="ros2", library="test")
        from moto_vib_ros.recording.bagio import TYPESTORE

        msgdef, _ = TYPESTORE.generate_msgdef(T.INPUT_TYPES[T.ROAD_FRONT])
        sid = w.register_schema(T.INPUT_TYPES[T.ROAD_FRONT], "ros2msg", msgdef.encode())
        ch = w.register_channel(T.ROAD_FRONT, "cdr", sid)
        for k in range(2000):
            t_ns = 10**18 + k * 5_000_000
            w.add_message(ch, t_ns, encode(T.INPUT_TYPES[T.ROAD_FRONT], "r", t_ns, (0.0, 0.0, 1e-4 * k)), t_ns)
        w.finish()
    with pytest.raises(FastReadUnsupportedError, match="without message index"):
        read_arrays([path])
    ride = load_bag(path)  # the library path reads it all the same
    np.testing.assert_allclose(ride.streams[T.ROAD_FRONT].v, 1e-4 * np.arange(2000))


def test_a_cut_short_or_flipped_file_is_refused_not_half_read(tmp_path):
    bag = _reencoded(tmp_path, "zstd", extra_vectors=False)
    files, _ = bag_files(bag)
    data = bytearray(files[0].read_bytes())
    files[0].write_bytes(bytes(data[: len(data) // 2]))
    with pytest.raises(FastReadUnsupportedError, match="magic"):
        read_arrays(files)
    data[len(data) // 3] ^= 0x40  # inside a chunk's compressed records
    files[0].write_bytes(bytes(data))
    with pytest.raises(FastReadUnsupportedError):
        read_arrays(files)
