"""``moto-vib exposure BAG --out DIR``: ISO 2631-1 whole-body vibration of a ride, offline.

Seat vertical acceleration (``/imu/seat``, gravity removed) weighted by Wk; the clause 6 quantities,
the Directive 2002/44/EC daily values and the times to reach its action and limit values, in
``exposure.json``, ``report.md`` and ``exposure.png``. When the bag holds the node's live exposure
(``/moto_vib/exposure/*``), its last values are put beside the offline ones.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.dsp.iso2631 import (
    ACTION_A8,
    EIGHT_HOURS_S,
    HEALTH_CAUTION_A8,
    LIMIT_A8,
    comfort_reactions,
    health_guidance_zone,
    running_rms,
    summarise,
    weighted_acceleration,
)
from moto_vib_ros.model import STANDARD_GRAVITY
from moto_vib_ros.recording.dataset import load_bag


def bridge_missing(t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The weighting filter needs a uniform record: where samples are missing (left out by the input
    check), stamps one median step apart are inserted and their values linearly interpolated; the
    samples that were there are kept as they are."""
    d = np.diff(t)
    if not d.size:
        return t, v
    dt = float(np.median(d))
    holes = np.flatnonzero(d > 1.5 * dt)
    if not holes.size:
        return t, v
    pieces = [t[: holes[0] + 1]]
    for j, i in enumerate(holes):
        n = round(d[i] / dt) - 1
        pieces.append(t[i] + d[i] * np.arange(1, n + 1) / (n + 1))
        pieces.append(t[i + 1 : (holes[j + 1] + 1) if j + 1 < holes.size else t.size])
    tt = np.concatenate(pieces)
    return tt, np.interp(tt, t, v)


def exposure_of_bag(bag: str | Path, topic: str = T.IMU_SEAT, gravity: float = STANDARD_GRAVITY,
                    daily_exposure_s: float = EIGHT_HOURS_S) -> tuple[dict[str, Any], np.ndarray, np.ndarray]:
    ride = load_bag(bag)
    if topic not in ride.streams:
        raise ValueError(f"{bag}: no topic {topic}; topics are {', '.join(sorted(ride.streams))}")
    s = ride.streams[topic]
    excluded = sum(s.rejected.values())
    if s.t.size < 2 or excluded > s.t.size:  # more left out than kept: no honest exposure figure
        raise ValueError(f"{bag}: {topic} has {s.t.size} valid samples and {excluded} left out "
                         f"({', '.join(f'{k}: {n}' for k, n in s.rejected.items()) or 'none'}); expected a "
                         "mostly valid seat acceleration")
    offset = gravity if s.msgtype == "sensor_msgs/msg/Imu" else 0.0  # IMUs report specific force
    t, v = bridge_missing(s.t, s.v)
    aw, fs = weighted_acceleration(t, v - offset)
    if t.size < fs:
        raise ValueError(f"{bag}: {topic} spans {t.size / fs:.2f} s; expected at least 1 s of samples")
    summary = summarise(t, aw, daily_exposure_s).as_dict()
    out: dict[str, Any] = {"bag": str(bag), "topic": topic, "weighting": "Wk", "sample_rate_hz": fs,
                           "daily_exposure_h": daily_exposure_s / 3600.0, "offline": summary,
                           "excluded_samples": dict(s.rejected),
                           "comfort_reactions": comfort_reactions(summary["aw_rms"]),
                           "health_guidance_zone": health_guidance_zone(summary["a8"])}
    for side, live_topic in T.EXPOSURE_TOPICS.items():
        if live_topic in ride.vector3:
            _, v = ride.vector3[live_topic]
            out[f"live_{side}"] = {"running_rms": float(v[-1, 0]), "a8": float(v[-1, 1]), "vdv": float(v[-1, 2])}
    return out, t, aw


def make_exposure_report(bag: str | Path, out_dir: str | Path, topic: str = T.IMU_SEAT,
                         daily_exposure_s: float = EIGHT_HOURS_S) -> dict[str, Any]:
    from moto_vib_ros.analysis.figures import plot_exposure

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    res, t, aw = exposure_of_bag(bag, topic, daily_exposure_s=daily_exposure_s)
    off = res["offline"]
    plot_exposure(t - t[0], aw, running_rms(t, aw), off["aw_rms"], ACTION_A8, LIMIT_A8,
                  f"ISO 2631-1 seat vertical exposure: {Path(bag).name}", out / "exposure.png")
    (out / "exposure.json").write_text(json.dumps(res, indent=2, default=float))
    h = lambda s: "never" if not np.isfinite(s) else f"{s / 3600:.2f} h"  # noqa: E731
    excluded = res["excluded_samples"]
    note = (f"Samples left out by the input check and bridged by interpolation: "
            f"{', '.join(f'{k} {n}' for k, n in excluded.items())}." if excluded else "")
    lines = [f"# ISO 2631-1 exposure: `{bag}` ({topic}, Wk)", "", *([note, ""] if note else []),
             "| quantity | value |", "|---|---|",
             f"| duration | {off['duration_s']:.1f} s |", f"| a_w (r.m.s.) | {off['aw_rms']:.4f} m/s^2 |",
             f"| MTVV (1 s) | {off['mtvv']:.4f} m/s^2 (ratio {off['mtvv_ratio']:.2f}; > 1.5 needs additional "
             "methods) |",
             f"| VDV | {off['vdv']:.4f} m/s^1.75 (ratio {off['vdv_ratio']:.2f}; > 1.75 needs additional methods) |",
             f"| crest factor | {off['crest_factor']:.2f} (> 9 needs additional methods) |",
             f"| A({res['daily_exposure_h']:g} h of riding) | {off['a8']:.4f} m/s^2 |",
             f"| time to the action value 0.5 m/s^2 / limit 1.15 m/s^2 | {h(off['time_to_action_a8_s'])} / "
             f"{h(off['time_to_limit_a8_s'])} |",
             f"| time to the VDV action 9.1 / limit 21 | {h(off['time_to_action_vdv_s'])} / "
             f"{h(off['time_to_limit_vdv_s'])} |",
             f"| comfort (ISO 2631-1 Annex C, a_w) | {' / '.join(res['comfort_reactions'])} |",
             f"| health guidance caution zone (Annex B, A(8) {HEALTH_CAUTION_A8[0]}-{HEALTH_CAUTION_A8[1]} m/s^2) | "
             f"{res['health_guidance_zone']} |", ""]
    for side in ("measured", "predicted"):
        live = res.get(f"live_{side}")
        if live:
            lines.append(f"Live node ({side} seat): A(8) {live['a8']:.4f} m/s^2, VDV {live['vdv']:.4f} m/s^1.75")
    lines += ["", "![exposure](exposure.png)", ""]
    (out / "report.md").write_text("\n".join(lines))
    return res
