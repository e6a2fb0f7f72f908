"""What the *untuned* batches of `diagnose` cases share: stream rates, a road met along a ride of varying
speed, and one diagnosis printed the way the README quotes it (``pytest -s``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose import diagnose
from moto_vib_ros.model import load_model
from moto_vib_ros.model.effects import EFFECT_TYPES

from support.effect_plants import PLANT_RATE_HZ, TravelledRoad
from support.plants import MultiSine

T_S = np.arange(0.0, 50.0, 1.0 / PLANT_RATE_HZ)  # 50 s rides on the plant's grid


def rates(road: float, seat: float, head: float, force: float) -> dict[str, float]:
    """Each stream's rate [Hz] (both roads at the road's)."""
    return {T.ROAD_FRONT: road, T.ROAD_REAR: road, T.IMU_SEAT: seat, T.IMU_HEAD: head, T.SEAT_FORCE: force}


def travelled(seed: int, road_class: str, speed_law, wheelbase_m: float):
    """``(v, front, rear)``: an ISO 8608 profile over distance met at ``speed_law = (v, x)``, the rear tyre
    ``wheelbase_m`` behind."""
    v, x = speed_law
    profile = MultiSine.iso8608(np.random.default_rng(seed), road_class, 1.0, f_lo=0.05, f_hi=4.0)  # cycles/m
    return v, TravelledRoad(profile, x, v), TravelledRoad(profile, x, v, behind_m=wheelbase_m)


def diagnosed(bag: Path, tag: str) -> dict[str, Any]:
    """``diagnose(bag).to_dict()``, printed: verdict, every effect with its intervals, NRMSE before -> after."""
    res = diagnose(bag, load_model()).to_dict()
    found = [(e["name"], e["parameters"], e["intervals"]) for e in res["effects"]]
    b, a = res["error_before"], res["error_after"]
    print(f"\n{tag}: {res['verdict']}; {found}; seat/head/force {b['seat_nrmse']}/{b['head_nrmse']}/"
          f"{b['force_nrmse']} -> {a['seat_nrmse']}/{a['head_nrmse']}/{a['force_nrmse']}; "
          f"not reported {[(r['name'], r['reason']) for r in res.get('not_reported', [])]}")
    return res


def by_name(res: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The effects found by name (each kind at most once), every one's value inside its own interval and no
    interval holding its parameter's null value (such an effect is never reported)."""
    effects = {e["name"]: e for e in res["effects"]}
    assert len(effects) == len(res["effects"]), res["effects"]
    for e in res["effects"]:
        params = EFFECT_TYPES[e["name"]].PARAMETERS
        for k, (lo, hi) in e["intervals"].items():
            assert lo <= e["parameters"][k] <= hi, (e["name"], k, lo, hi)
            null = params[k].null if k in params else None
            assert null is None or not lo <= null <= hi, (e["name"], k, lo, hi, "holds its null")
    return effects
