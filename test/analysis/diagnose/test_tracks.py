"""Tracks of the found parameters over a ride (moto_vib_ros/analysis/diagnose/tracks.py), on SYNTHETIC rides
whose head IMU's sensitivity drifts (a MEMS accelerometer warming up: test/support/effect_plants.py scales what
it reads by a gain rising linearly with plant time, 1.02 -> 1.14 over 150 s), and whose rear damper heats (its
compression and rebound coefficients falling linearly by 25 % over 180 s, integrated by the plant's own RK4).

One value cannot fit the ride: the windows must each hold the value of their time in their 95 % intervals, and
the trend per hour hold the plant's.
"""

from __future__ import annotations

import json

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.cli import main

from support.effect_plants import PLANT_RATE_HZ, rk4_plant, shifted, steady_state_plant, write_ride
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


def test_a_damper_that_heats_is_an_element_law_with_its_trend(tmp_path):
    """The rear damper's law (2000 / 7000 N s/m, the model's linear 4000) falls by 25 % over the ride; the
    effect found is handed to the tracks, which fit it on each window as the whole ride's law is finalised."""
    from moto_vib_ros.analysis.diagnose.tracks import parameter_tracks
    from moto_vib_ros.model import load_model
    from moto_vib_ros.model.effects import AsymmetricDamping
    from moto_vib_ros.recording.dataset import load_bag

    seconds, c_lin, drop, warm = 180.0, 4000.0, 0.25, 1.0
    law = {"c_compression": 2000.0, "c_rebound": 7000.0}

    def at(name, tt):  # the plant's coefficient at plant time tt
        return law[name] * (1 - drop * tt / seconds)

    front = MultiSine.random(np.random.default_rng(302), f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
    t = np.arange(0.0, seconds, 1.0 / PLANT_RATE_HZ)
    cc, cr = law["c_compression"], law["c_rebound"]
    heating = {"rear_suspension": lambda e, v, tt: ((cc if v < 0 else cr) * (1 - drop * tt / seconds) - c_lin) * v}
    out = rk4_plant(Plant.paper(), front, shifted(front, 0.15), t, timed_tensions=heating)
    rates = {T.ROAD_FRONT: 400, T.ROAD_REAR: 400, T.IMU_SEAT: 400, T.IMU_HEAD: 400, T.SEAT_FORCE: 400}
    bag = write_ride(tmp_path / "ride", Plant.paper(), out, t, front, shifted(front, 0.15), rates, 302,
                     warmup_s=warm, label="a damper that heats")
    found = AsymmetricDamping("rear_suspension", at("c_compression", 0.5 * seconds), at("c_rebound", 0.5 * seconds))
    tracks = {tr.parameter: tr for tr in parameter_tracks(load_bag(bag), load_model(), (found,), 400.0)}
    print(f"\nLAW TRACKS: {tracks}")
    assert set(tracks) == set(law)
    for name, tr in tracks.items():
        assert len(tr.t_s) == 4  # 179 s: four windows of 45 s
        for ts, lo, hi in zip(tr.t_s, tr.low, tr.high, strict=True):
            true = at(name, ts + warm)  # the ride starts 1 s into the plant's time
            assert lo <= true <= hi, (name, ts, lo, hi, true)
        lo, hi = tr.trend_interval
        assert lo <= -drop * law[name] / seconds * 3600 <= hi, (name, tr.trend_interval)
    assert tracks["c_rebound"].trend_interval[1] < 0  # the rebound's fall is resolved
