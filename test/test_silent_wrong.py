"""Inputs that once gave a number where there should have been a refusal: a bag's file list leaving its
folder or naming a file twice, a pipe given as a file, a replay of no topic, a negative speed, stamps that
run backwards, a road beyond a motorcycle's reach, a model whose head is its seat. Each is one line, exit 2.
The bags here are copies of the bundled SYNTHETIC sample."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys

import pytest
import yaml

from moto_vib_ros.model import package_share
from moto_vib_ros.topics import INPUT_TYPES as T_TYPES

NATIVE = package_share() / "bags" / "iso8608_class_c"


def _run(*args, timeout=120):
    run = subprocess.run([sys.executable, "-m", "moto_vib_ros", *map(str, args)], capture_output=True, text=True,
                         check=False, timeout=timeout)
    assert "Traceback" not in run.stderr, run.stderr
    return run


def _one_line_refusal(run, *needles):
    assert run.returncode == 2, (run.returncode, run.stderr)
    assert len(run.stderr.strip().splitlines()) == 1, run.stderr
    for needle in needles:
        assert needle in run.stderr, run.stderr


def _bag_listing(tmp_path, edit):
    bag = tmp_path / "bag"
    shutil.copytree(NATIVE, bag)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())
    files = meta["rosbag2_bagfile_information"]["relative_file_paths"]
    edit(files, bag)
    (bag / "metadata.yaml").write_text(yaml.safe_dump(meta))
    return bag


@pytest.mark.parametrize("command", ["exposure", "validate", "export"])
def test_a_file_list_leaving_the_bag_is_refused(tmp_path, command):
    other = tmp_path / "other"
    other.mkdir()

    def outside(files, bag):
        shutil.copy(bag / files[0], other / "x.mcap")
        files[0] = "../other/x.mcap"
    bag = _bag_listing(tmp_path, outside)
    _one_line_refusal(_run(command, bag, "--out", tmp_path / "o"), "'../other/x.mcap', outside the bag's folder")
    assert not (tmp_path / "o").exists()


def test_a_file_listed_twice_is_refused(tmp_path):
    bag = _bag_listing(tmp_path, lambda files, bag: files.append(files[0]))
    _one_line_refusal(_run("exposure", bag, "--out", tmp_path / "o"), "times; expected each file once")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_pipe_given_as_a_bag_a_model_or_an_mcap_is_refused_at_once(tmp_path):
    fifo = tmp_path / "pipe.mcap"
    os.mkfifo(fifo)
    # each would block on open or read for ever; refused from its kind alone
    _one_line_refusal(_run("exposure", fifo, "--out", tmp_path / "o", timeout=30), "not a regular file")
    _one_line_refusal(_run("validate", NATIVE, "--model", fifo, "--out", tmp_path / "o", timeout=30),
                      "not a regular file")
    _one_line_refusal(_run("recover", fifo, timeout=30), "not a regular file")
    _one_line_refusal(_run("validate", NATIVE, "--reference", fifo, "--out", tmp_path / "o", timeout=30),
                      "not a regular file")
    (tmp_path / "m.yaml").write_text("time: {column: t}\ntopics: {/imu/seat: {column: seat}}\n")
    os.mkfifo(tmp_path / "pipe.csv")
    pipe, mapping = tmp_path / "pipe.csv", tmp_path / "m.yaml"
    _one_line_refusal(_run("import", pipe, "--mapping", mapping, "--out", tmp_path / "b", timeout=30),
                      "not a regular file")
    _one_line_refusal(_run("import", mapping, "--mapping", pipe, "--out", tmp_path / "b", timeout=30),
                      "not a regular file")
    _one_line_refusal(_run("exposure", "/dev/zero", "--out", tmp_path / "o", timeout=30), "not a regular file")
    bag = _bag_listing(tmp_path, lambda files, bag: (os.remove(bag / files[0]), os.mkfifo(bag / files[0])))
    _one_line_refusal(_run("exposure", bag, "--out", tmp_path / "o", timeout=30), "not a regular file")


def _rewritten(tmp_path, name, edit):
    """The bundled ride rewritten with ``edit(streams)`` applied (SYNTHETIC, like the ride itself)."""
    from moto_vib_ros.recording.dataset import load_bag
    from moto_vib_ros.synthetic.sample_bags import write_input_bag

    streams = {k: (s.t.copy(), s.v.copy()) for k, s in load_bag(NATIVE).streams.items()}
    edit(streams)
    return write_input_bag(tmp_path / name, streams, "SYNTHETIC bundled ride, edited")


@pytest.mark.parametrize("command", ["diagnose", "report"])
def test_a_negative_forward_speed_is_refused_not_read_as_a_negative_wheelbase(tmp_path, command):
    def backwards(streams):
        t, v = streams["/vehicle/speed"]
        streams["/vehicle/speed"] = (t, -v)
    bag = _rewritten(tmp_path, "reversed", backwards)
    _one_line_refusal(_run(command, bag, "--out", tmp_path / "o", timeout=300),
                      "/vehicle/speed: median speed -6.5", "expected the forward speed")


def test_stamps_running_backwards_in_log_order_are_refused_not_analysed_reversed(tmp_path):
    from moto_vib_ros.recording.bagio import BagRecorder
    from moto_vib_ros.recording.dataset import load_bag
    from moto_vib_ros.synthetic.sample_bags import message_for

    from support.messages import serialize

    ride = load_bag(NATIVE)
    bag = tmp_path / "reversed"
    with BagRecorder(bag, split_duration_s=0, custom_data={"synthetic": "true"}) as rec:
        rec.add_topic("/imu/seat", T_TYPES["/imu/seat"])
        # logged in order of arrival, but the seat's header stamps count down: a file written time-reversed
        seat = ride.streams["/imu/seat"]
        for k, (t, v) in enumerate(zip(seat.t[::-1], seat.v[::-1], strict=True)):
            rec.write("/imu/seat", int((seat.t[0] + k / 400) * 1e9), serialize(message_for("/imu/seat", t, v),
                                                                                  T_TYPES["/imu/seat"]))
    _one_line_refusal(_run("exposure", bag, "--out", tmp_path / "o"),
                      "/imu/seat's stamps fall in 100% of steps in the order the messages were logged")


def test_a_road_in_mm_given_as_m_is_refused_by_simulate(tmp_path):
    csv, out = tmp_path / "road.csv", tmp_path / "y.csv"
    # 15 m of road: a profile in mm written as m; the live gate's range of a road displacement is 0.5 m
    csv.write_text("t,road_front\n" + "\n".join(f"{k / 100},{15 * (k >= 200)}" for k in range(300)) + "\n")
    _one_line_refusal(_run("simulate", csv, "--out", out), "road_front is 15 at row 201",
                      "expected a road displacement in m within 0.5 m of its median")
    assert not out.exists()
    csv.write_text("t,road_front\n0,0\n0.01,\n0.02,0\n")
    _one_line_refusal(_run("simulate", csv, "--out", out), "road_front has 1 empty or non-finite values")


def _paper_model():
    from moto_vib_ros.model import package_share as share

    return yaml.safe_load((share() / "config" / "paper_model.yaml").read_text())


@pytest.mark.parametrize(("edit", "needle"), [
    (lambda m: m.update(head="seat"), "field 'head': got 'seat', expected a node other than the seat"),
    (lambda m: m.update(head="chassis"), "field 'head': got 'chassis', expected one of the rider's segments"),
    (lambda m: m.update(rider=["seat", *m["rider"]]), "field 'seat': got 'seat', expected the seat pan"),
])
def test_a_head_that_is_the_seat_or_no_rider_segment_is_refused(tmp_path, edit, needle):
    model = _paper_model()
    edit(model)
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(model))
    _one_line_refusal(_run("frf", "--model", tmp_path / "m.yaml", "--out", tmp_path / "o"), needle)


def test_a_model_of_1500_nodes_is_refused_before_any_matrix_is_built(tmp_path):
    model = _paper_model()
    model["nodes"] += [{"name": f"n{k}", "mass": 1.0} for k in range(1491)]
    model["elements"] += [{"name": f"e{k}", "between": [f"n{k}", f"n{k + 1}" if k < 1490 else "chassis"],
                           "stiffness": 1e4, "damping": 10.0} for k in range(1491)]
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(model))
    csv = tmp_path / "road.csv"
    csv.write_text("t,road_front\n" + "\n".join(f"{k / 100},0" for k in range(100)) + "\n")
    for args in (("frf", "--model", tmp_path / "m.yaml", "--out", tmp_path / "o"),
                 ("simulate", csv, "--model", tmp_path / "m.yaml", "--out", tmp_path / "y.csv")):
        _one_line_refusal(_run(*args, timeout=60), "field 'nodes': got '1500 nodes', expected at most 100")


def _lab_csv(tmp_path, t, seat):
    csv = tmp_path / "log.csv"
    rows = (f"{float(a)!r},{repr(float(b)) if math.isfinite(b) else ''}" for a, b in zip(t, seat, strict=True))
    csv.write_text("t,seat\n" + "\n".join(rows) + "\n")
    return csv


def test_a_mapping_unit_that_is_a_list_is_refused(tmp_path):
    csv = _lab_csv(tmp_path, [0.0, 0.01], [9.8, 9.9])
    (tmp_path / "m.yaml").write_text("time: {column: t, unit: [s]}\ntopics: {/imu/seat: {column: seat}}\n")
    _one_line_refusal(_run("import", csv, "--mapping", tmp_path / "m.yaml", "--out", tmp_path / "b"),
                      "'time.unit': got ['s'], expected one of s, ms, us, ns")
    (tmp_path / "m.yaml").write_text("time: {column: t}\ntopics: {/imu/seat: {column: seat, unit: {g: 1}}}\n")
    _one_line_refusal(_run("import", csv, "--mapping", tmp_path / "m.yaml", "--out", tmp_path / "b"),
                      "'topics./imu/seat.unit': got {'g': 1}")


@pytest.mark.parametrize(("times", "start", "year"), [
    ("ns", None, "9.46685e+17 s since the epoch (beyond the calendar)"),  # ns since 2000 declared as s
    ("s", "1900-01-01T00:00:00Z", "the year 1900"),
    ("s", "2040-06-01T00:00:00Z", "the year 2040"),
])
def test_import_times_a_ros_stamp_cannot_hold_are_refused_and_leave_no_bag(tmp_path, times, start, year):
    import numpy as np

    t = np.arange(2000) / 500
    if times == "ns":
        t = 946684800e9 + t * 1e9 + 1e11
    csv = _lab_csv(tmp_path, t, 9.81 + np.sin(t))
    start_key = f", start: '{start}'" if start else ""
    (tmp_path / "m.yaml").write_text(f"time: {{column: t{start_key}}}\ntopics: {{/imu/seat: {{column: seat}}}}\n")
    _one_line_refusal(_run("import", csv, "--mapping", tmp_path / "m.yaml", "--out", tmp_path / "b"),
                      year, "expected times a ROS stamp holds, 1970 to 2038")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv", "m.yaml"]


def test_an_import_column_almost_all_empty_gives_no_exposure(tmp_path):
    import numpy as np

    t = np.arange(4000) / 1000
    seat = np.full(t.size, np.nan)
    seat[[1000, 1001]] = 9.81  # 99.95 % of the cells empty
    csv = _lab_csv(tmp_path, t, seat)
    (tmp_path / "m.yaml").write_text("time: {column: t}\ntopics: {/imu/seat: {column: seat}}\n")
    run = _run("import", csv, "--mapping", tmp_path / "m.yaml", "--out", tmp_path / "b")
    assert run.returncode == 0 and "2 samples (3998 empty or non-finite cells left out)" in run.stdout, run.stdout
    _one_line_refusal(_run("exposure", tmp_path / "b", "--out", tmp_path / "o"),
                      "/imu/seat: 2 finite samples over 0.001 s; expected a measured signal of at least 16 samples")


@pytest.mark.parametrize("command", ["exposure", "validate", "report"])
@pytest.mark.parametrize("topic", ["/imu/seat", "/imu/head"])
def test_a_topic_whose_every_sample_is_out_of_range_is_named_as_such(tmp_path, command, topic):
    def far(streams):
        t, v = streams[topic]
        streams[topic] = (t, v * 1000)  # in mm/s^2: beyond the gate's +-1000 m/s^2 about gravity
    bag = _rewritten(tmp_path, "far", far)
    extra = ("--topic", topic) if command == "exposure" else ()
    _one_line_refusal(_run(command, bag, *extra, "--out", tmp_path / "o"),
                      f"{topic} has messages, but every sample was left out (out_of_range")
