"""Measurement at real size: `moto-vib diagnose` of a one-hour SYNTHETIC ride whose rear damper heats, its law
(2000 N s/m in compression, 7000 in rebound, the model's linear 4000) falling by 25 % over the hour.

The ride is the test plant's (test/support/effect_plants.py: RK4 at 2 kHz in its own coordinates, the law a
function of plant time, every stream at 400 Hz with realistic sensor noise), written once into ``--cache``
(default ``benchmarks/.cache``); writing it is not part of the figures. Measured in the same run, each in its
own process (peak resident memory of the child): rosbags' raw iteration of the bag (the baseline), and the
whole `moto-vib diagnose` command. Printed: the effect found, and each window's track of the law's two
coefficients against the plant's value at that time (inside the 95 % interval or not), and the trends.

    python benchmarks/law_tracks_long_ride.py [--minutes 60] [--cache DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_long_ride import DIAGNOSE, RAW_ITERATION, _child

from moto_vib_ros import topics as T

LAW = {"c_compression": 2000.0, "c_rebound": 7000.0}
C_LINEAR, DROP, WARMUP_S, SEED = 4000.0, 0.25, 1.0, 302
RATES = {T.ROAD_FRONT: 400.0, T.ROAD_REAR: 400.0, T.IMU_SEAT: 400.0, T.IMU_HEAD: 400.0, T.SEAT_FORCE: 400.0}


def _ride(cache: Path, minutes: float) -> Path:
    folder = cache / f"heating_damper_{minutes:g}min"
    if (folder / "ride" / "metadata.yaml").exists():
        return folder / "ride"
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
    from support.effect_plants import PLANT_RATE_HZ, rk4_plant, shifted, write_ride
    from support.plants import MultiSine, Plant

    seconds = 60.0 * minutes
    cc, cr = LAW["c_compression"], LAW["c_rebound"]
    t0 = time.perf_counter()
    front = MultiSine.random(np.random.default_rng(SEED), f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
    rear = shifted(front, 0.15)
    t = np.arange(0.0, seconds + WARMUP_S, 1.0 / PLANT_RATE_HZ)
    heating = {"rear_suspension": lambda e, v, tt: ((cc if v < 0 else cr) * (1 - DROP * tt / seconds) - C_LINEAR) * v}
    out = rk4_plant(Plant.paper(), front, rear, t, timed_tensions=heating)
    folder.mkdir(parents=True, exist_ok=True)
    write_ride(folder / "ride", Plant.paper(), out, t, front, rear, RATES, SEED, warmup_s=WARMUP_S,
               label="a damper that heats over the ride")
    print(f"SYNTHETIC ride written in {time.perf_counter() - t0:.0f} s to {folder / 'ride'}")
    return folder / "ride"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--cache", type=Path, default=Path(__file__).parent / ".cache")
    args = ap.parse_args()
    bag = _ride(args.cache, args.minutes)
    seconds = 60.0 * args.minutes
    t_raw, m_raw, n = _child(RAW_ITERATION, str(bag))
    with tempfile.TemporaryDirectory() as tmp:
        t_diag, m_diag, _ = _child(DIAGNOSE, "diagnose", str(bag), "--out", f"{tmp}/d", "--quiet")
        doc = json.loads(Path(tmp, "d", "diagnosis.json").read_text())
    print(f"# {args.minutes:g}-minute SYNTHETIC ride, {int(n):,} messages")
    print(f"  rosbags raw iteration (baseline) {t_raw:7.1f} s  peak {m_raw:6.0f} MB")
    print(f"  moto-vib diagnose                {t_diag:7.1f} s  peak {m_diag:6.0f} MB  = {t_diag / t_raw:.2f}x")
    print(f"  verdict {doc['verdict']}; effects {[(e['name'], e['parameters']) for e in doc['effects']]}")
    held = 0
    tracks = [tr for tr in doc["tracks"] if tr["parameter"] in LAW]
    for tr in tracks:
        true_trend = -DROP * LAW[tr["parameter"]] / seconds * 3600.0
        print(f"  track {tr['parameter']}: trend {tr['trend_per_hour']:.0f} {tr['trend_interval']} per hour "
              f"(plant {true_trend:.0f})")
        for ts, v, lo, hi in zip(tr["t_s"], tr["value"], tr["low"], tr["high"], strict=True):
            true = LAW[tr["parameter"]] * (1 - DROP * (ts + WARMUP_S) / seconds)
            held += lo <= true <= hi
            print(f"    {ts:7.1f} s  {v:7.0f} [{lo:7.0f}, {hi:7.0f}]  plant {true:7.0f}"
                  f"  {'held' if lo <= true <= hi else 'MISSED'}")
    print(f"  {held} of {sum(len(tr['t_s']) for tr in tracks)} windows hold the plant's value")


if __name__ == "__main__":
    main()
