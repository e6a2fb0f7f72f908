"""Measurement (not a speed benchmark): over noise seeds, how often `diagnose` names a ride of two regimes as
such, and how often the 95 % intervals of the effect it finds after the change, and of the moment, hold the
truth. SYNTHETIC rides of the test plant (test/support/effect_plants.py, solved exactly through the change,
its state continuous): a multisine road, the seat cushion k x 0.6, c x 0.7 from 55 s of 120 s, the rear road
measured; each seed its own road, noise and stream rates (200-1000 Hz).

    python benchmarks/regime_coverage.py --rides 10
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose import diagnose
from moto_vib_ros.model import load_model

CHANGE_S, TRUE = 55.0, {"stiffness_factor": 0.6, "damping_factor": 0.7}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rides", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=120.0)
    args = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
    from support.effect_plants import ride_changed_mid_ride

    named = moment = 0
    covered = dict.fromkeys(TRUE, 0)
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.rides):
            rng = np.random.default_rng(7000 + i)
            rates = {tp: float(rng.choice([200, 250, 400, 500, 1000]))
                     for tp in (T.ROAD_FRONT, T.IMU_SEAT, T.IMU_HEAD, T.SEAT_FORCE)}
            rates[T.ROAD_REAR] = rates[T.ROAD_FRONT]
            bag = ride_changed_mid_ride(Path(tmp) / f"ride{i}", rng, "seat_cushion",
                                        (TRUE["stiffness_factor"], TRUE["damping_factor"]), CHANGE_S, args.seconds,
                                        rates, 7000 + i, "regime coverage measurement")
            res = diagnose(bag, load_model()).to_dict()
            found = [e for e in res["effects"] if e["name"] == "element_change"
                     and e["parameters"].get("element") == "seat_cushion" and e.get("from_s") is not None]
            changes = res["stationarity"]["before"]["changes"]
            ok = res["verdict"] == "explained" and len(res["effects"]) == 1 and len(found) == 1
            named += ok
            held = any(c["interval_s"][0] <= CHANGE_S <= c["interval_s"][1] for c in changes)
            moment += held
            line = f"ride {i}: rates {sorted(set(rates.values()))}: {res['verdict']}"
            if found:
                e = found[0]
                line += f", from {e['from_s']} s"
                for k, true in TRUE.items():
                    lo, hi = e["intervals"][k]
                    covered[k] += lo <= true <= hi
                    line += f", {k} {e['parameters'][k]:.4f} [{lo:.4f}, {hi:.4f}]"
            print(line + f"; the moment's interval holds {CHANGE_S:g} s: {held}", flush=True)
    print(f"named as two regimes with the seat cushion's change: {named} of {args.rides}; the moment's interval "
          f"holds it: {moment}; the parameters' intervals hold them: "
          + ", ".join(f"{k} {v}" for k, v in covered.items()))


if __name__ == "__main__":
    main()
