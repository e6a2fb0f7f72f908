"""Broken inputs to the offline commands: one line naming the file or argument and what to do, exit 2,
no traceback, nothing written over (the bags here are damaged copies of the bundled SYNTHETIC sample)."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.model import package_share
from moto_vib_ros.recording.bagio import BagRecorder
from moto_vib_ros.synthetic.sample_bags import message_for

from support.messages import serialize

NATIVE = package_share() / "bags" / "iso8608_class_c"
MCAP = "iso8608_class_c_0.mcap"


def _copy(tmp_path, name):
    d = tmp_path / name
    shutil.copytree(NATIVE, d)
    return d


def _damage(tmp_path, kind):
    if kind == "missing":
        return tmp_path / "nothing_here"
    if kind == "empty_folder":
        (tmp_path / "empty").mkdir()
        return tmp_path / "empty"
    d = _copy(tmp_path, kind)
    data = bytearray((d / MCAP).read_bytes())
    if kind == "no_metadata":
        (d / "metadata.yaml").unlink()
    elif kind == "zero_bytes":
        (d / MCAP).write_bytes(b"")
    elif kind == "truncated":
        (d / MCAP).write_bytes(bytes(data[: len(data) // 3]))
    elif kind == "bit_flips":
        for i in range(100_000, len(data), 50_000):
            data[i] ^= 0xFF
        (d / MCAP).write_bytes(bytes(data))
    elif kind == "garbage_metadata":
        (d / "metadata.yaml").write_text("::: not yaml [\n")
    return d


KINDS = {"missing": "no such bag", "empty_folder": "an empty folder or not a bag",
         "no_metadata": "run 'moto-vib recover", "zero_bytes": "damaged bag", "truncated": "damaged bag",
         "bit_flips": "damaged bag", "garbage_metadata": "damaged bag"}
COMMANDS = ("validate", "exposure", "diagnose", "report", "export")
# every kind of damage once (commands in turn; they share one reader), and every command on a truncated bag
CASES = sorted({(k, COMMANDS[i % len(COMMANDS)]) for i, k in enumerate(KINDS)} | {("truncated", c) for c in COMMANDS})


@pytest.mark.parametrize("kind,command", CASES)
def test_damaged_bags_give_one_line(tmp_path, kind, command):
    message = KINDS[kind]
    bag = _damage(tmp_path, kind)
    run = subprocess.run([sys.executable, "-m", "moto_vib_ros", command, str(bag), "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, check=False, timeout=300)
    assert run.returncode == 2, run.stderr
    assert "Traceback" not in run.stderr and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert message in run.stderr and str(bag) in run.stderr


def test_a_contract_topic_of_the_wrong_type_is_refused(tmp_path):
    bag = tmp_path / "wrong"
    with BagRecorder(bag, split_duration_s=0, custom_data={"synthetic": "true"}) as rec:
        rec.add_topic(T.IMU_SEAT, "geometry_msgs/msg/PointStamped")  # a seat IMU written as a point
        for k in range(300):
            rec.write(T.IMU_SEAT, 10**9 + k * 10**7,
                      serialize(message_for(T.ROAD_FRONT, 1.0 + k * 0.01, 9.81), "geometry_msgs/msg/PointStamped"))
    run = subprocess.run([sys.executable, "-m", "moto_vib_ros", "exposure", str(bag), "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, check=False)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert "topic /imu/seat is geometry_msgs/msg/PointStamped; expected sensor_msgs/msg/Imu" in run.stderr


@pytest.mark.parametrize("argv,message", [
    (["exposure", str(NATIVE), "--out", "o", "--daily-hours", "nan"], "--daily-hours: got 'nan'"),
    (["sensitivity", "--speed-kmh", "-5"], "--speed-kmh: got '-5', expected a speed [km/h] > 0"),
    (["frf", "--out", "o", "--f-min", "inf"], "--f-min: got 'inf'"),
    (["frf", "--out", "o", "--points", "many"], "--points: got 'many'"),
    (["replay", str(NATIVE), "--rate", "nan"], "--rate: got 'nan'"),
    (["sensitivity", "--bounds-factor", "0.5", "-2"], "--bounds-factor: got '-2'"),
])
def test_bad_numbers_in_options_are_refused(tmp_path, argv, message):
    run = subprocess.run([sys.executable, "-m", "moto_vib_ros", *argv], cwd=tmp_path, capture_output=True,
                         text=True, check=False)
    assert run.returncode == 2 and "Traceback" not in run.stderr, run.stderr
    assert message in run.stderr and len(run.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_outputs_never_overwrite_inputs_or_files(tmp_path):
    csv = tmp_path / "road.csv"
    text = "t,road_front\n" + "\n".join(f"{k / 100},{0.001 * (k % 7)}" for k in range(300)) + "\n"
    csv.write_text(text)
    run = subprocess.run([sys.executable, "-m", "moto_vib_ros", "simulate", str(csv), "--out", str(csv)],
                         capture_output=True, text=True, check=False)
    assert run.returncode == 2 and "is the input CSV" in run.stderr and csv.read_text() == text
    (tmp_path / "afile").write_text("keep")
    run = subprocess.run([sys.executable, "-m", "moto_vib_ros", "frf", "--out", str(tmp_path / "afile")],
                         capture_output=True, text=True, check=False)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert "is a file; expected a folder for the outputs" in run.stderr
    assert (tmp_path / "afile").read_text() == "keep"


BLOCK_ROS = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('rclpy', 'rosgraph_msgs', 'std_msgs', 'geometry_msgs', 'sensor_msgs'):
            raise ModuleNotFoundError(f"No module named '{name}'", name=name)
        return None
sys.meta_path.insert(0, Block())
"""


@pytest.mark.parametrize("code", [
    "from moto_vib_ros.cli import main; sys.exit(main(['replay', sys.argv[1]]))",
    "from moto_vib_ros.ros.entry import node_main; sys.exit(node_main([]))",
])
def test_without_the_ros_extras_the_node_and_replay_say_how_to_install_them(code):
    run = subprocess.run([sys.executable, "-c", BLOCK_ROS + code, str(NATIVE)], capture_output=True, text=True,
                         check=False)
    assert run.returncode == 2 and "Traceback" not in run.stderr, run.stderr
    assert "pip install -e '.[ros]'" in run.stderr and len(run.stderr.strip().splitlines()) == 1
