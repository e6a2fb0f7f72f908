"""Streams that are not what the topic contract says are named, never analysed as if they were.

The sensor faults are applied to the bundled SYNTHETIC ride (bags/iso8608_class_c), whose IMUs follow
the contract: an IMU in g, one with gravity removed, one upside down, one that switches to g mid-ride,
an all-zero seat, and seat and head IMUs at 10 and 30 Hz.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.cli import main
from moto_vib_ros.dsp.plausibility import imu_level, stream_findings
from moto_vib_ros.recording.contract_bag import write_contract_bag
from moto_vib_ros.recording.dataset import load_bag

G = T.STANDARD_GRAVITY
BAG = Path(__file__).resolve().parents[2] / "bags" / "iso8608_class_c"


@pytest.fixture(scope="module")
def clean():
    ride = load_bag(BAG)
    return {k: (s.t, s.v) for k, s in ride.streams.items() if k in T.INPUT_TYPES}


def test_the_contract_ride_has_no_finding(clean):
    assert {T.IMU_SEAT, T.IMU_HEAD, T.SEAT_FORCE} <= set(clean)
    for topic, (t, v) in clean.items():
        assert stream_findings(topic, t, v, band_top_hz=80.0) == [], topic


@pytest.mark.parametrize(("mean", "reading"), [(9.81, "m/s^2 with gravity"), (1.0, "g with gravity"),
                                               (0.02, "gravity removed"), (-9.8, "upside down"),
                                               (8.0, "m/s^2 with gravity"), (4.0, None)])
def test_levels(mean, reading):
    assert imu_level(mean) == reading


def _faulty(clean, fault: str):
    streams = dict(clean)
    t, v = streams[T.IMU_SEAT]
    th, vh = streams[T.IMU_HEAD]
    if fault == "g":
        streams[T.IMU_SEAT] = (t, v / G)
    elif fault == "gravity_removed":
        streams[T.IMU_SEAT], streams[T.IMU_HEAD] = (t, v - G), (th, vh - G)
    elif fault == "upside_down":
        streams[T.IMU_HEAD] = (th, -vh)
    elif fault == "switch_to_g":
        mid = t[0] + 0.5 * (t[-1] - t[0])
        streams[T.IMU_SEAT] = (t, np.where(t < mid, v, v / G))
    elif fault == "zero":
        streams[T.IMU_SEAT] = (t, np.zeros_like(v))
    else:  # a rate: every k-th sample of both rider IMUs
        k = round(float(1 / np.median(np.diff(t))) / float(fault))
        streams[T.IMU_SEAT], streams[T.IMU_HEAD] = (t[::k], v[::k]), (th[::k], vh[::k])
    return streams


CASES = [("g", "/imu/seat: mean vertical specific force 1.00 ", "as an IMU in g"),
         ("gravity_removed", "/imu/seat: mean vertical specific force", "gravity removed"),
         ("upside_down", "/imu/head: mean vertical specific force -9.8", "upside down"),
         ("switch_to_g", "/imu/seat: its level changes at", "m/s^2 (g with gravity); expected one unit"),
         ("zero", "/imu/seat: every sample is all zero", "expected a measured signal")]


@pytest.mark.parametrize(("fault", "first", "second"), CASES)
@pytest.mark.parametrize("command", ["exposure", "validate", "diagnose"])
def test_a_sensor_off_contract_is_one_line_and_exit_2(tmp_path, capsys, clean, fault, first, second, command):
    bag = tmp_path / "bag"
    write_contract_bag(bag, _faulty(clean, fault), {"synthetic": "true"}, frame_prefix="test_")
    code = main([command, str(bag), "--out", str(tmp_path / "out"), *(["--quiet"] if command == "diagnose" else [])])
    err = capsys.readouterr().err
    if command == "exposure" and fault == "upside_down":  # exposure reads the seat only: the head is not used
        assert code == 0, err
        return
    assert code == 2, err
    assert first in err and second in err and len(err.strip().splitlines()) == 1, err
    if fault == "switch_to_g":  # the switch at 45 s of the 90 s ride, located to its 5 s window
        assert 40.0 <= float(re.search(r"changes at ([\d.]+) s", err).group(1)) <= 45.0
    assert not (tmp_path / "out" / "diagnosis.json").exists() and not (tmp_path / "out" / "exposure.json").exists()


@pytest.mark.parametrize(("rate", "command", "ok"), [(10, "validate", False), (10, "exposure", False),
                                                     (30, "exposure", False), (30, "diagnose", False),
                                                     (100, "validate", True), (100, "exposure", False)])
def test_a_rate_below_the_band_is_refused(tmp_path, capsys, clean, rate, command, ok):
    bag = tmp_path / "bag"
    write_contract_bag(bag, _faulty(clean, str(rate)), {"synthetic": "true"}, frame_prefix="test_")
    args = [command, str(bag), "--out", str(tmp_path / "out"), *(["--quiet"] if command == "diagnose" else [])]
    code = main(args)
    err = capsys.readouterr().err
    if ok:
        assert code == 0, err
        return
    top = "80 Hz" if command == "exposure" else "20 Hz"
    nyquist = float(re.search(r"resolves content only to ([\d.]+) Hz", err).group(1))
    assert code == 2 and nyquist == pytest.approx(rate / 2, rel=0.05) and top in err, err
