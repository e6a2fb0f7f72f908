"""Stamp jumps offline: a clock step splits a ride into time-line segments analysed each on its own, never
sorted into one; a single stamp off its line is an outlier (the live gate's rule). The bags are the bundled
SYNTHETIC sample ride re-stamped as a logger whose clock stepped would have written it (log time runs on)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.cli import main
from moto_vib_ros.dsp.conditioning import JUMP_CONFIRM, InputGate, Verdict, time_lines
from moto_vib_ros.dsp.iso2631 import summarise, weighted_acceleration
from moto_vib_ros.model import package_share
from moto_vib_ros.recording.bagio import BagRecorder
from moto_vib_ros.recording.contract_bag import encode_contract
from moto_vib_ros.recording.dataset import load_bag

NATIVE = package_share() / "bags" / "iso8608_class_c"


@pytest.fixture(scope="module")
def clean():
    return load_bag(NATIVE)


def _restamped(path, ride, stamp_of):
    """The ride's messages in log order (log time = the clean stamp), header stamps ``stamp_of(topic, t, i)``."""
    events = sorted((t, topic, i, v) for topic, s in ride.streams.items()
                    for i, (t, v) in enumerate(zip(s.t, s.v, strict=True)))
    with BagRecorder(path, split_duration_s=0, flush_period_s=1e9, custom_data={"synthetic": "true"}) as rec:
        for topic in ride.streams:
            rec.add_topic(topic, T.INPUT_TYPES[topic])
        for t, topic, i, v in events:
            rec.write(topic, round(t * 1e9), encode_contract(topic, stamp_of(topic, t, i), v, "synthetic_"))
    return path


def test_time_lines_follow_the_live_gates_rule():
    rng = np.random.default_rng(4)
    t = np.cumsum(rng.uniform(0.002, 0.003, 4000))
    spoilt = t.copy()
    spoilt[[500, 900, 1300, 1700]] = [1e8, 0.0, -1.0, t[1700] + 86400.0]  # single stamps off the line
    spoilt[2000:] -= 30.0  # a clock stepping back 30 s ...
    spoilt[3000:] += 3600.0  # ... and on an hour
    line = time_lines(spoilt)
    assert np.flatnonzero(line < 0).tolist() == [500, 900, 1300, 1700]
    assert [int(np.flatnonzero(line == k)[0]) for k in (1, 2)] == [2000, 3000] and line.max() == 2
    # the gate rejects the same outliers and follows the same jumps, JUMP_CONFIRM - 1 samples later
    gate = InputGate("x", limit=1.0)
    verdicts = [gate.check(float(s), 0.0) for s in spoilt]
    assert [i for i, v in enumerate(verdicts) if v is Verdict.TIME_JUMP] == [2000 + JUMP_CONFIRM - 1,
                                                                              3000 + JUMP_CONFIRM - 1]
    assert gate.stats.rejected["outlier_stamp"] == 4 + 2 * (JUMP_CONFIRM - 1)
    # a gap under 10 s, and small steps back (out of order), stay on the line; a lone pair at the end does not
    t2 = np.concatenate([t[:100], t[100:] + 5.0])
    t2[[40, 41]] = t2[[41, 40]]
    assert time_lines(t2).max() == 0 and time_lines(t2).min() == 0
    assert time_lines(np.concatenate([t, [1e6, 1e6 + 0.001]]))[-2:].tolist() == [-1, -1]


def test_a_clock_step_back_30_s_splits_the_ride_and_exposure_combines_the_segments(tmp_path, clean):
    t0 = min(s.t[0] for s in clean.streams.values())
    bag = _restamped(tmp_path / "stepped", clean, lambda topic, t, i: t - 30.0 if t - t0 >= 45.0 else t)
    ride = load_bag(bag)
    assert len(ride.segments) == 2 and {j["topic"] for j in ride.stamp_jumps} == set(clean.streams)
    for seg, half in zip(ride.segments, (lambda t: t - t0 < 45.0, lambda t: t - t0 >= 45.0), strict=True):
        for topic, s in clean.streams.items():  # each segment is its half of the clean ride, on its own line
            assert seg.streams[topic].t.size == np.count_nonzero(half(s.t))
    assert main(["exposure", str(bag), "--out", str(tmp_path / "e")]) == 0
    res = json.loads((tmp_path / "e" / "exposure.json").read_text())
    assert main(["exposure", str(NATIVE), "--out", str(tmp_path / "clean")]) == 0
    ref = json.loads((tmp_path / "clean" / "exposure.json").read_text())["offline"]
    assert len(res["segments"]) == 2 and res["offline"]["duration_s"] == pytest.approx(ref["duration_s"], rel=1e-3)
    for k in ("aw_rms", "mtvv", "vdv", "a8"):  # only the weighting filter's restart differs from the clean ride
        assert res["offline"][k] == pytest.approx(ref[k], rel=0.005), k
    # what sorting the two time lines into one record gives (the old behaviour): not the ride's exposure
    s = clean.streams[T.IMU_SEAT]
    stamps = np.where(s.t - t0 >= 45.0, s.t - 30.0, s.t)
    order = np.argsort(stamps, kind="stable")
    aw, _ = weighted_acceleration(stamps[order], s.v[order] - 9.80665)
    stitched = summarise(stamps[order], aw)  # 90 s of riding counted as 60 s, two signals interleaved
    assert stitched.duration_s < 0.7 * ref["duration_s"] and abs(stitched.aw_rms / ref["aw_rms"] - 1) > 0.03
    assert "Stamp jumps split the record into 2 segments" in (tmp_path / "e" / "report.md").read_text()


def test_validate_and_diagnose_name_the_segment_they_analyse(tmp_path, clean):
    t0 = min(s.t[0] for s in clean.streams.values())
    bag = _restamped(tmp_path / "stepped", clean, lambda topic, t, i: t + 3600.0 if t - t0 >= 60.0 else t)
    assert main(["validate", str(bag), "--out", str(tmp_path / "v")]) == 0
    res = json.loads((tmp_path / "v" / "validation.json").read_text())
    assert [s["analysed"] for s in res["segments"]] == [True, False]
    assert "+3600.0 s on" in res["segments_note"] and "never stitched" in (tmp_path / "v" / "report.md").read_text()
    assert res["quantities"]["sth"]["coherent_bins"] >= 20


def test_single_outlier_stamps_are_left_out_and_counted(tmp_path, clean):
    bad = {101: 1e8, 2002: 0.0, 4003: -1.0, 6004: None}  # sample index on /imu/seat -> stamp (None: a day later)

    def stamp_of(topic, t, i):
        if topic != T.IMU_SEAT or i not in bad:
            return t
        return t + 86400.0 if bad[i] is None else bad[i]

    ride = load_bag(_restamped(tmp_path / "outliers", clean, stamp_of))
    seat = ride.streams[T.IMU_SEAT]
    assert not ride.segments and seat.rejected == {"outlier_stamp": 2, "bad_stamp": 2}  # -1 and 0: not a stamp
    assert seat.t.size == clean.streams[T.IMU_SEAT].t.size - 4 and np.all(np.diff(seat.t) > 0)
