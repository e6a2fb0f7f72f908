"""Nothing lost: recover beside a live writer, a lab's own message type, a full disk; names that collide;
two runs into one output folder. Each case fails on the code path that lost data."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import yaml
from mcap.writer import CompressionType, Writer

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.fleet import find_rides, ride_keys
from moto_vib_ros.outputs import OutputError, new_folder, output_folder
from moto_vib_ros.recording import bagio, recover
from moto_vib_ros.recording.bagio import BagError, BagRecorder, read_raw
from moto_vib_ros.recording.recover import recover_bag
from moto_vib_ros.synthetic.sample_bags import message_for

from support.messages import serialize

LIVE_WRITER = textwrap.dedent("""
    import sys, time
    from moto_vib_ros.recording.bagio import BagRecorder
    from moto_vib_ros.recording.bagio import TYPESTORE
    from moto_vib_ros.synthetic.sample_bags import message_for
    def serialize(msg, msgtype):  # rosbags' serializer, as support.messages
        return bytes(TYPESTORE.serialize_cdr(msg, msgtype))
    rec = BagRecorder(sys.argv[1], split_duration_s=0, flush_period_s=0.2)
    rec.add_topic("/road/front", "geometry_msgs/msg/PointStamped")
    print("ready", flush=True)
    k = 0
    while True:
        rec.write("/road/front", 1_000_000 * k, serialize(message_for("/road/front", k * 1e-3, 0.001),
                  "geometry_msgs/msg/PointStamped"))
        k += 1
        time.sleep(0.0005)
""")


def _point(t: float, z: float) -> bytes:
    return serialize(message_for(T.ROAD_FRONT, t, z), T.INPUT_TYPES[T.ROAD_FRONT])


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file() and p.name != bagio.WRITER_LOCK}


def test_recover_refuses_a_bag_a_live_recorder_process_is_writing(tmp_path):
    bag = tmp_path / "live"
    proc = subprocess.Popen([sys.executable, "-c", LIVE_WRITER, str(bag)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(1.0)
        with pytest.raises(BagError, match=r"is being written by pid \d+.*stop the recording first"):
            recover_bag(bag)
        assert sorted(p.name for p in bag.iterdir() if not p.name.startswith(".")) == ["live_0.mcap",
                                                                                      "metadata.yaml"]
    finally:
        proc.kill()
        proc.wait(timeout=10)
    report = recover_bag(bag)  # the writer is dead: its lock went with it
    n = report["message_count"]
    assert n > 300
    stamps = [t for _, _, t, _ in read_raw(bag)]
    assert stamps == [1_000_000 * k for k in range(n)]  # every message kept, in order, none invented
    assert not (bag / bagio.WRITER_LOCK).exists()


def _custom_bag(folder, n=3000):
    """A bag of a lab's own message type (acme_msgs/msg/Strain: float64 value), cut inside its last chunk."""
    folder.mkdir()
    f = folder / f"{folder.name}_0.mcap"
    with open(f, "wb") as fh:
        w = Writer(fh, chunk_size=32 * 1024, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="lab logger")
        sid = w.register_schema("acme_msgs/msg/Strain", "ros2msg", b"float64 value\n")
        cid = w.register_channel("/strain", "cdr", sid)
        for k in range(n):
            t = 1_000_000 * (k + 1)
            w.add_message(cid, t, b"\x00\x01\x00\x00" + np.float64(k).tobytes(), t, k)
        w.finish()
    meta = {"rosbag2_bagfile_information": {"version": 9, "storage_identifier": "mcap",
                                            "relative_file_paths": [f.name], "message_count": n, "files": []}}
    (folder / "metadata.yaml").write_text(yaml.safe_dump(meta))
    os.truncate(f, f.stat().st_size // 2)
    return f


def test_recover_of_a_bag_with_a_custom_message_type_is_readable_and_repeatable(tmp_path):
    bag = tmp_path / "strain"
    _custom_bag(bag)
    report = recover_bag(bag)
    n = report["message_count"]
    assert 0 < n < 3000
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    (entry,) = info["topics_with_message_count"]
    assert entry["topic_metadata"]["type"] == "acme_msgs/msg/Strain" and entry["message_count"] == n
    values = [np.frombuffer(raw[4:], np.float64)[0] for _, _, _, raw in read_raw(bag)]
    assert values == list(range(n))
    again = recover_bag(bag)  # a second recover finds a complete bag and keeps it
    assert again["message_count"] == n and again["files"]["strain_0.mcap"]["status"] == "complete"


def test_recover_without_room_for_the_copy_changes_nothing(tmp_path, monkeypatch):
    bag = tmp_path / "full"
    _custom_bag(bag)
    before = _snapshot(bag)
    monkeypatch.setattr(recover.shutil, "disk_usage", lambda _: type("U", (), {"free": 1000})())
    with pytest.raises(BagError, match=r"MiB free.*nothing was changed"):
        recover_bag(bag)
    assert _snapshot(bag) == before


def test_recover_that_meets_a_full_disk_mid_write_changes_nothing(tmp_path, monkeypatch):
    bag = tmp_path / "enospc"
    _custom_bag(bag)
    before = _snapshot(bag)
    real = recover._rewrite

    def half_then_full(f, sv):  # the device fills up part-way through the copy
        real(f, sv)
        with open(f, "r+b") as fh:
            fh.truncate(f.stat().st_size // 3)
        raise OSError(errno.ENOSPC, "No space left on device", str(f))

    monkeypatch.setattr(recover, "_rewrite", half_then_full)
    with pytest.raises(BagError, match=r"No space left on device.*nothing was changed"):
        recover_bag(bag)
    assert _snapshot(bag) == before  # no partial rewrite in place of the .mcap, no temporary left
    monkeypatch.setattr(recover, "_rewrite", real)
    assert recover_bag(bag)["message_count"] > 0  # and a later recover, with room, keeps everything salvaged


def test_recover_of_a_bare_mcap_file(tmp_path, capsys):
    from moto_vib_ros.cli import main

    f = _custom_bag(tmp_path / "bare")
    bare = tmp_path / "cut.mcap"
    f.rename(bare)
    damaged = bare.read_bytes()
    assert main(["recover", str(bare)]) == 0
    assert "recovered" in capsys.readouterr().out
    assert (tmp_path / "cut.mcap.damaged").read_bytes() == damaged
    from mcap.reader import make_reader

    with open(bare, "rb") as fh:
        assert make_reader(fh).get_summary() is not None


def test_fleet_keys_stay_distinct_when_readable_names_collide(tmp_path):
    root = tmp_path / "r"
    for where in ("a/b", "a__b"):
        bag = root / where
        with BagRecorder(bag, split_duration_s=0) as rec:
            rec.add_topic(T.ROAD_FRONT, T.INPUT_TYPES[T.ROAD_FRONT])
            rec.write(T.ROAD_FRONT, 1, _point(0.0, 0.0))
    rides = find_rides(root)
    assert len(rides) == 2
    keys = ride_keys(root, rides)
    assert len(keys) == 2 and set(keys.values()) == set(rides)
    assert all(k.startswith("a__b-") for k in keys)  # both renamed visibly, the same on every rerun
    assert ride_keys(root, rides) == keys


def test_fleet_follows_folder_symlinks_and_refuses_loops(tmp_path):
    store, season = tmp_path / "store", tmp_path / "season"
    with BagRecorder(store / "ride1", split_duration_s=0) as rec:
        rec.add_topic(T.ROAD_FRONT, T.INPUT_TYPES[T.ROAD_FRONT])
        rec.write(T.ROAD_FRONT, 1, _point(0.0, 0.0))
    season.mkdir()
    (season / "monday").symlink_to(store / "ride1", target_is_directory=True)
    (season / "loop").symlink_to(season, target_is_directory=True)  # a link back up the tree
    rides = find_rides(season)
    assert rides == [season / "monday"]


def test_export_names_are_distinct_when_topics_collide(tmp_path):
    from moto_vib_ros.recording.export import export_bag

    bag = tmp_path / "bag"
    with BagRecorder(bag, split_duration_s=0) as rec:
        for topic, z in (("/a/b", 1.0), ("/a_b", 2.0)):
            rec.add_topic(topic, T.INPUT_TYPES[T.ROAD_FRONT])
            for k in range(5):
                rec.write(topic, 1_000_000 * (k + 1), _point(k * 1e-3, z))
    meta = export_bag(bag, tmp_path / "out")
    files = {t: meta["topics"][t]["file"] for t in ("/a/b", "/a_b")}
    assert len(set(files.values())) == 2
    import pandas as pd

    for topic, z in (("/a/b", 1.0), ("/a_b", 2.0)):
        table = pd.read_csv(tmp_path / "out" / files[topic])
        assert len(table) == 5 and (table["point.z"] == z).all()
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted([*files.values(), "export.json"])


HOLDER = textwrap.dedent("""
    import sys, time
    from moto_vib_ros.outputs import output_folder
    with output_folder(sys.argv[1]) as stage:
        (stage / "half.txt").write_text("first run")
        print("holding", flush=True)
        time.sleep(60)
""")


def test_a_second_run_into_a_busy_output_folder_is_refused(tmp_path, capsys):
    from moto_vib_ros.cli import main

    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "holding"
        assert main(["frf", "--out", str(out), "--points", "20"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"pid {proc.pid}" in err and "another moto-vib run" in err
        assert not (out / "frf.csv").exists() and not (out / "half.txt").exists()  # nothing of either yet
    finally:
        proc.kill()
        proc.wait(timeout=10)
    assert main(["frf", "--out", str(out), "--points", "20"]) == 0  # the lock went with the dead run
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "am.png", "dpmi.png", "frf.csv", "sth.png", "summary.json"]
    assert not [p for p in out.iterdir() if p.name.startswith(".staging")]


def test_a_failed_run_leaves_no_partial_outputs(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "diagnosis.json").write_text('{"verdict": "earlier"}')
    with pytest.raises(RuntimeError), output_folder(out) as stage:
        (stage / "diagnosis.json").write_text('{"verdict": "half"}')
        raise RuntimeError("the run dies before its report is complete")
    assert json.loads((out / "diagnosis.json").read_text()) == {"verdict": "earlier"}
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["diagnosis.json"]
    with pytest.raises(RuntimeError), new_folder(tmp_path / "fresh") as stage:
        (stage / "a.csv").write_text("1")
        raise RuntimeError("export dies")
    assert not (tmp_path / "fresh").exists()
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "x").write_text("keep")
    with pytest.raises(OutputError, match="not an empty folder"), new_folder(tmp_path / "taken"):
        pass
    assert (tmp_path / "taken" / "x").read_text() == "keep"
