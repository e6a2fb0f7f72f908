"""Bag recording: rotation, rosbags-readable output, salvage of a killed writer (SIGKILL)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import yaml

from moto_vib_ros import topics as T
from moto_vib_ros.recording.bagio import BagError, BagRecorder, message_counts, read_messages
from moto_vib_ros.recording.recover import recover_bag
from moto_vib_ros.synthetic.sample_bags import message_for

from support.messages import serialize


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


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_batches_write_the_files_single_messages_write(tmp_path, compression):
    """write_batch (records packed in one struct call each) against write (mcap's own add_message): the
    same bytes in every file and the same metadata, with two topics, log times out of order and repeated,
    batches of 1-700 that straddle the 1 s splits and chunks that overflow (256 KiB)."""
    from moto_vib_ros.recording.mcap_append import fast_path_works

    assert fast_path_works()  # with the installed mcap (else write_batch is write, and this proves nothing)
    rng = np.random.default_rng(4)
    msgs = []
    for k in range(12000):
        t = k / 4000 + (0.002 if k % 97 == 0 else 0.0)  # every 97th 2 ms late: out of order
        topic = T.ROAD_FRONT if k % 3 else T.IMU_HEAD
        data = _point(t, k * 1e-6) if topic == T.ROAD_FRONT else serialize(message_for(topic, t, 9.81),
                                                                           T.INPUT_TYPES[topic])
        msgs.append((topic, round(t * 1e9), data))
    bags = {}
    for kind in ("one_by_one", "batches"):
        bags[kind] = bag = tmp_path / kind
        with BagRecorder(bag, split_duration_s=1.0, flush_period_s=1e6, compression=compression) as rec:
            for topic in (T.ROAD_FRONT, T.IMU_HEAD):
                rec.add_topic(topic, T.INPUT_TYPES[topic])
            if kind == "one_by_one":
                for m in msgs:
                    rec.write(*m)
            else:
                k = 0
                while k < len(msgs):
                    n = int(rng.integers(1, 700))
                    rec.write_batch(msgs[k : k + n])
                    k += n
    names = sorted(p.name.rsplit("_", 1)[-1] for p in bags["one_by_one"].glob("*.mcap"))
    assert len(names) == 3
    for name in names:
        a = (bags["one_by_one"] / f"one_by_one_{name}").read_bytes()
        b = (bags["batches"] / f"batches_{name}").read_bytes()
        assert a == b, name
    meta = [yaml.safe_load((b / "metadata.yaml").read_text())["rosbag2_bagfile_information"] for b in bags.values()]
    for m in meta:
        for f in m["files"]:
            f["path"] = f["path"].rsplit("_", 1)[-1]
        m["relative_file_paths"] = [p.rsplit("_", 1)[-1] for p in m["relative_file_paths"]]
    assert meta[0] == meta[1]
    assert message_counts(bags["batches"]) == {T.ROAD_FRONT: 8000, T.IMU_HEAD: 4000}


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
    with pytest.raises(BagError, match="being written by pid"):  # the writer is alive: refused, nothing moved
        recover_bag(bag)
    assert sorted(p.name for p in bag.iterdir()) == [".writer.lock", "bag_0.mcap", "metadata.yaml"]
    os.close(rec._lock)  # the writer dies: the kernel frees its lock
    f = bag / "bag_0.mcap"
    os.truncate(f, f.stat().st_size - 2500)  # the writer died inside its last chunk (~1.6 kB of index after it)
    with pytest.raises(BagError, match="moto-vib recover"):
        list(read_messages(bag))
    damaged = f.read_bytes()
    report = recover_bag(bag)
    entry = report["files"]["bag_0.mcap"]
    assert entry["status"] == "truncated" and not report["damaged"]
    # the small last chunk is one zstd block, cut: its 100 messages cannot be decoded, all others are kept
    assert report["message_count"] == 1900
    assert len(list(read_messages(bag))) == report["message_count"]
    assert (bag / entry["kept_as"]).read_bytes() == damaged  # nothing destroyed
    assert (bag / "metadata.yaml.before_recover").exists()


def _chunked_bag(path, n=20000, per_chunk=2000):
    """A bag of ``n`` road messages in chunks of ``per_chunk`` (each flush closes a chunk)."""
    rec = BagRecorder(path, split_duration_s=0, flush_period_s=1e9)  # only the flushes below close chunks
    rec.add_topic(T.ROAD_FRONT, T.INPUT_TYPES[T.ROAD_FRONT])
    for k in range(n):
        rec.write(T.ROAD_FRONT, 1_000_000 * k, _point(k / 1000, 1e-6 * k))
        if k % per_chunk == per_chunk - 1:
            rec.flush()
    rec.close()
    return path / f"{path.name}_0.mcap"


def _chunk_spans(data: bytes) -> list[tuple[int, int]]:
    """(start, end) of every Chunk record's body, walking the MCAP records by their length prefixes."""
    pos, spans = 8, []
    while pos + 9 <= len(data):
        op, length = data[pos], int.from_bytes(data[pos + 1:pos + 9], "little")
        if op == 0x06:
            spans.append((pos + 9, pos + 9 + length))
        if op == 0x02:
            break
        pos += 9 + length
    return spans


def test_a_ten_percent_truncation_keeps_the_cut_chunk(tmp_path):
    """A file of one large chunk (a 4 MB writer chunk, zstd) cut 10 % before its end: the whole messages
    of the cut chunk are kept, not the chunk dropped whole (which would leave 0 messages)."""
    from mcap.writer import CompressionType, Writer

    from moto_vib_ros.recording.bagio import TYPESTORE

    bag = tmp_path / "big"
    bag.mkdir()
    f = bag / "big_0.mcap"
    msgdef, _ = TYPESTORE.generate_msgdef(T.INPUT_TYPES[T.ROAD_FRONT])
    rng = __import__("numpy").random.default_rng(3)  # noisy values: the chunk does not compress to nothing
    with open(f, "wb") as fh:
        w = Writer(fh, chunk_size=4 * 2**20, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="test")
        sid = w.register_schema(T.INPUT_TYPES[T.ROAD_FRONT], "ros2msg", msgdef.encode())
        cid = w.register_channel(T.ROAD_FRONT, "cdr", sid)
        for k in range(20000):
            w.add_message(cid, 1_000_000 * k, _point(k / 1000, float(rng.normal())), 1_000_000 * k, k)
        w.finish()
    (start, end), = _chunk_spans(f.read_bytes())
    os.truncate(f, start + int(0.9 * (end - start)))  # the writer died with 90 % of its chunk on disk
    report = recover_bag(bag)
    entry = report["files"]["big_0.mcap"]
    assert entry["status"] == "truncated" and entry["from_partial_chunk"] == report["message_count"]
    assert report["message_count"] >= 0.75 * 20000
    stamps = [t for _, _, t, _ in read_messages(bag)]
    assert stamps == [1_000_000 * k for k in range(len(stamps))]  # a prefix, in order, none invented


def test_a_bit_flip_is_reported_damaged_and_the_other_chunks_kept(tmp_path, capsys):
    from moto_vib_ros.cli import main

    f = _chunked_bag(tmp_path / "flip", n=20000, per_chunk=2000)
    data = bytearray(f.read_bytes())
    spans = _chunk_spans(bytes(data))
    assert len(spans) == 10
    start, end = spans[4]
    data[(start + end) // 2] ^= 0x10  # inside the fifth chunk's compressed records
    f.write_bytes(bytes(data))
    assert main(["recover", str(tmp_path / "flip")]) == 0
    out = capsys.readouterr().out
    assert "damaged" in out and "DAMAGED" in out and "flip_0.mcap.damaged" in out
    report_again = recover_bag(tmp_path / "flip")  # now complete: left as it is, nothing more kept
    entry = report_again["files"]["flip_0.mcap"]
    assert entry["status"] == "complete" and "kept_as" not in entry
    n = report_again["message_count"]
    assert n == 20000 - 2000  # exactly the one chunk whose CRC failed is lost
    assert (tmp_path / "flip" / "flip_0.mcap.damaged").read_bytes() == bytes(data)
    assert (tmp_path / "flip" / "metadata.yaml.before_recover.1").exists()  # each recover keeps the last


WRITER = textwrap.dedent("""
    import sys, time
    from moto_vib_ros.recording.bagio import BagRecorder
    from moto_vib_ros.recording.bagio import TYPESTORE
    from moto_vib_ros.synthetic.sample_bags import message_for
    def serialize(msg, msgtype):  # rosbags' serializer, as support.messages
        return bytes(TYPESTORE.serialize_cdr(msg, msgtype))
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
