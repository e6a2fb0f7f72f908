"""Bag recording: rotation, rosbags-readable output, salvage of a killed writer (SIGKILL)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
import yaml

from moto_vib_ros import topics as T
from moto_vib_ros.recording.bagio import BagError, BagRecorder, message_counts, read_messages, recover_bag, serialize
from moto_vib_ros.recording.samples import message_for


def _point(t: float, z: float) -> bytes:
    return serialize(message_for(T.ROAD_FRONT, t, z), T.INPUT_TYPES[T.ROAD_FRONT])


def test_record_rotate_and_read(tmp_path):
    bag = tmp_path / "bag"
    with BagRecorder(bag, split_duration_s=1.0, custom_data={"synthetic": "true"}) as rec:
        rec.add_topic(T.ROAD_FRONT, T.INPUT_TYPES[T.ROAD_FRONT])
        for k in range(3500):
            t = k / 1000
            rec.write(T.ROAD_FRONT, round(t * 1e9), _point(t, k * 1e-6))
    files = sorted(p.name for p in bag.glob("*.mcap"))
    assert files == ["bag_0.mcap", "bag_1.mcap", "bag_2.mcap", "bag_3.mcap"]
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["message_count"] == 3500 and meta["custom_data"]["synthetic"] == "true"
    assert [f["message_count"] for f in meta["files"]] == [1000, 1000, 1000, 500]
    msgs = list(read_messages(bag))
    assert len(msgs) == 3500
    assert msgs[-1][3].point.z == pytest.approx(3499e-6)
    assert message_counts(bag) == {T.ROAD_FRONT: 3500}


def test_recorder_refuses_existing_dir_and_unknown_type(tmp_path):
    (tmp_path / "x").mkdir()
    with pytest.raises(BagError, match="exists already"):
        BagRecorder(tmp_path / "x")
    rec = BagRecorder(tmp_path / "y")
    with pytest.raises(BagError, match="unknown message type"):
        rec.add_topic("/a", "no_pkg/msg/Nothing")
    rec.close()


def test_truncated_file_is_salvaged(tmp_path):
    bag = tmp_path / "bag"
    rec = BagRecorder(bag, split_duration_s=0)
    rec.add_topic(T.ROAD_FRONT, T.INPUT_TYPES[T.ROAD_FRONT])
    for k in range(2000):
        rec.write(T.ROAD_FRONT, k * 1_000_000, _point(k / 1000, 0.0))
        if k % 100 == 99:
            rec.flush()
    rec.flush()
    f = bag / "bag_0.mcap"
    os.truncate(f, f.stat().st_size - 2500)  # the writer died inside its last chunk (~1.6 kB of index after it)
    with pytest.raises(BagError, match="moto-vib recover"):
        list(read_messages(bag))
    report = recover_bag(bag)
    assert not report["files"]["bag_0.mcap"]["complete"]
    assert 1800 <= report["message_count"] < 2000  # only the damaged last chunk(s) of 100 messages are lost
    assert len(list(read_messages(bag))) == report["message_count"]


WRITER = textwrap.dedent("""
    import sys, time
    from moto_vib_ros.recording.bagio import BagRecorder, serialize
    from moto_vib_ros.recording.samples import message_for
    rec = BagRecorder(sys.argv[1], split_duration_s=2.0, flush_period_s=0.5)
    rec.add_topic("/road/front", "geometry_msgs/msg/PointStamped")
    print("ready", flush=True)
    while True:
        t = time.time()
        rec.write("/road/front", time.time_ns(), serialize(message_for("/road/front", t, 0.001),
                  "geometry_msgs/msg/PointStamped"))
        time.sleep(0.001)
""")


def test_sigkill_loses_at_most_one_second(tmp_path):
    bag = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(bag)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    time.sleep(3.5)  # crosses a file rotation
    killed_at = time.time_ns()
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    report = recover_bag(bag)
    assert report["message_count"] > 1000
    last = max(t for _, _, t, _ in read_messages(bag))
    assert killed_at - last <= 1_000_000_000, f"lost {(killed_at - last) / 1e9:.2f} s"
    assert len(report["files"]) >= 2  # the rotated, completed file plus the salvaged one
