"""Tracks of the found parameters over a ride (moto_vib_ros/analysis/diagnose/tracks.py), on a SYNTHETIC ride
whose head IMU's sensitivity drifts (a MEMS accelerometer warming up: test/support/effect_plants.py scales what
it reads by a gain rising linearly with plant time, 1.02 -> 1.14 over 150 s).

One value cannot fit the ride: the windows must each hold the gain of their time in their 95 % intervals, the
track must be called drifting, and its trend per hour hold the plant's.
"""

from __future__ import annotations

import json

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.cli import main

from support.effect_plants import PLANT_RATE_HZ, shifted, steady_state_plant, write_ride
from support.plants import MultiSine, Plant

SECONDS, G0, G1 = 150.0, 1.02, 1.14


def test_a_drifting_sensor_gain_is_a_track_with_its_trend(tmp_path):
    plant = Plant.paper()
    front = MultiSine.random(np.random.default_rng(95), f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
    rear = shifted(front, 0.15)
    t = np.arange(0.0, SECONDS, 1.0 / PLANT_RATE_HZ)
    rates = {T.ROAD_FRONT: 500, T.ROAD_REAR: 500, T.IMU_SEAT: 400, T.IMU_HEAD: 400, T.SEAT_FORCE: 250}
    bag = write_ride(tmp_path / "ride", plant, steady_state_plant(plant, front, rear, t), t, front, rear, rates, 95,
                     sensor_gains={T.IMU_HEAD: lambda ts: G0 + (G1 - G0) * ts / SECONDS}, label="a drifting gain")
    assert main(["diagnose", str(bag), "--out", str(tmp_path / "d"), "--quiet"]) == 0
    res = json.loads((tmp_path / "d" / "diagnosis.json").read_text())
    print(f"\nTRACKS: {res['tracks']}")
    assert [(e["name"], e["parameters"]["topic"]) for e in res["effects"]] == [("sensor_gain", T.IMU_HEAD)]
    (tr,) = res["tracks"]
    assert tr["parameter"] == "gain" and tr["drifts"] and len(tr["t_s"]) == 3  # 150 s: three windows of 50 s
    for ts, lo, hi in zip(tr["t_s"], tr["low"], tr["high"], strict=True):
        true = G0 + (G1 - G0) * ts / SECONDS  # the plant starts with the ride
        assert lo <= true <= hi, (ts, lo, hi, true)
    lo, hi = tr["trend_interval"]
    assert lo <= (G1 - G0) / SECONDS * 3600 <= hi, tr
    assert "tracks.png" in res["figures"] and (tmp_path / "d" / "tracks.png").exists()
    assert "## Over the ride" in (tmp_path / "d" / "report.md").read_text()
    # a part of the ride (diagnose --start): the windows lie inside it, their times still from the ride's start
    from moto_vib_ros.analysis.diagnose.tracks import parameter_tracks
    from moto_vib_ros.model import load_model
    from moto_vib_ros.model.effects import SensorGain
    from moto_vib_ros.recording.dataset import load_bag

    gain = res["effects"][0]["parameters"]["gain"]
    (part,) = parameter_tracks(load_bag(bag).window(60.0), load_model(), (SensorGain(T.IMU_HEAD, gain),), 400.0)
    print(f"TRACK from 60 s: {part.t_s}, {part.value}")
    assert len(part.t_s) == 2 and all(60.0 < ts < SECONDS for ts in part.t_s), part  # 90 s: two windows of 45 s
    for ts, lo, hi in zip(part.t_s, part.low, part.high, strict=True):
        true = G0 + (G1 - G0) * ts / SECONDS
        assert lo <= true <= hi, (ts, lo, hi, true)
