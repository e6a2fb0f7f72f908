"""``moto-vib exposure BAG --out DIR``: ISO 2631-1 whole-body vibration of a ride, offline.

Seat vertical acceleration (``/imu/seat``, gravity removed) weighted by Wk; the clause 6 quantities,
the Directive 2002/44/EC daily values and the times to reach its action and limit values, in
``exposure.json``, ``report.md`` and ``exposure.png``. When the bag holds the node's live exposure
(``/moto_vib/exposure/*``), its last values are put beside the offline ones.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.html_report import write_html_report
from moto_vib_ros.dsp.iso2631 import (
    ACTION_A8,
    EIGHT_HOURS_S,
    HEALTH_CAUTION_A8,
    LIMIT_A8,
    combine_periods,
    comfort_reactions,
    health_guidance_zone,
    running_rms,
    summarise,
    weighted_acceleration,
)
from moto_vib_ros.dsp.plausibility import WK_BAND_TOP_HZ, check_streams
from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.model import STANDARD_GRAVITY
from moto_vib_ros.outputs import json_text, output_folder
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
                    daily_exposure_s: float = EIGHT_HOURS_S
                    ) -> tuple[dict[str, Any], list[tuple[np.ndarray, np.ndarray]]]:
    """ISO 2631-1 exposure of ``topic``: the result dictionary and the weighted record of every time-line
    segment, ``[(t [s], a_w [m/s^2]), ...]`` (one unless stamp jumps split the ride)."""
    ride = load_bag(bag)
    if topic not in ride.streams:
        raise MotoVibError(ride.missing(topic))
    check_streams({topic: (ride.streams[topic].t, ride.streams[topic].v)}, [topic], WK_BAND_TOP_HZ,
                  "ISO 2631-1's Wk weighting", source=str(bag))
    periods: list[tuple[np.ndarray, np.ndarray]] = []
    excluded: dict[str, int] = {}
    kept = 0
    short: list[float] = []
    for seg in ride.segments or [ride]:  # a stamp jump: each time line weighted on its own, never stitched
        if topic not in seg.streams:
            continue
        s = seg.streams[topic]
        for k, n in s.rejected.items():
            excluded[k] = excluded.get(k, 0) + n
        kept += s.t.size
        if s.t.size < 2:
            continue
        offset = gravity if s.msgtype == "sensor_msgs/msg/Imu" else 0.0  # IMUs report specific force
        t, v = bridge_missing(s.t, s.v)
        aw, fs = weighted_acceleration(t, v - offset)
        if t.size < fs:  # under 1 s: too short for the weighting filter and the 1 s MTVV
            short.append(float(t[-1] - t[0]))
            continue
        periods.append((t, aw))
    if kept < 2 or sum(excluded.values()) > kept:  # more left out than kept: no honest exposure figure
        raise MotoVibError(f"{bag}: {topic} has {kept} valid samples and {sum(excluded.values())} left out "
                           f"({', '.join(f'{k}: {n}' for k, n in excluded.items()) or 'none'}); expected a "
                           "mostly valid seat acceleration")
    if not periods:
        raise MotoVibError(f"{bag}: {topic} spans {max(short, default=0.0):.2f} s; expected at least 1 s of samples")
    summaries = [summarise(t, aw, daily_exposure_s) for t, aw in periods]
    summary = (summaries[0] if len(summaries) == 1 else combine_periods(summaries, daily_exposure_s)).as_dict()
    out: dict[str, Any] = {"bag": str(bag), "topic": topic, "weighting": "Wk", "sample_rate_hz": fs,
                           "daily_exposure_h": daily_exposure_s / 3600.0, "offline": summary,
                           "excluded_samples": excluded,
                           "comfort_reactions": comfort_reactions(summary["aw_rms"]),
                           "health_guidance_zone": health_guidance_zone(summary["a8"])}
    if len(ride.segments) > 1:
        out["segments"] = [{"stamp_start_s": float(t[0]), "stamp_end_s": float(t[-1]), **p.as_dict()}
                           for (t, _), p in zip(periods, summaries, strict=True)]
        out["segments_too_short_s"] = short
        out["stamp_jumps"] = ride.stamp_jumps
    for side, live_topic in T.EXPOSURE_TOPICS.items():
        if live_topic in ride.vector3:
            _, v = ride.vector3[live_topic]
            out[f"live_{side}"] = {"running_rms": float(v[-1, 0]), "a8": float(v[-1, 1]), "vdv": float(v[-1, 2])}
    return out, periods


def make_exposure_report(bag: str | Path, out_dir: str | Path, topic: str = T.IMU_SEAT,
                         daily_exposure_s: float = EIGHT_HOURS_S) -> dict[str, Any]:
    from moto_vib_ros.analysis.figures import plot_exposure

    out = Path(out_dir)
    with output_folder(out) as out:  # written whole at the end, one run at a time
        res, periods = exposure_of_bag(bag, topic, daily_exposure_s=daily_exposure_s)
        off = res["offline"]
        starts = np.cumsum([0.0] + [t[-1] - t[0] for t, _ in periods])  # segments end to end
        plot_exposure([(t - t[0] + t0, aw, running_rms(t, aw)) for (t, aw), t0 in zip(periods, starts, strict=False)],
                      off["aw_rms"], ACTION_A8, LIMIT_A8,
                      f"ISO 2631-1 seat vertical exposure: {Path(bag).name}", out / "exposure.png",
                      daily_exposure_s / 3600.0)
        (out / "exposure.json").write_text(json_text(res))
        h = lambda s: "never" if not np.isfinite(s) else f"{s / 3600:.2f} h"  # noqa: E731
        excluded = res["excluded_samples"]
        note = (f"Samples left out by the input check and bridged by interpolation: "
                f"{', '.join(f'{k} {n}' for k, n in excluded.items())}." if excluded else "")
        if "segments" in res:
            note += (f" Stamp jumps split the record into {len(res['segments'])} segments, each weighted on its own "
                     "time line and combined by ISO 2631-1 Annex B.3.1 (a_w) and 6.3.2 (VDV); the figure puts them "
                     "end to end.")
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
                 f"| health guidance caution zone (Annex B, A(8) {HEALTH_CAUTION_A8[0]}-{HEALTH_CAUTION_A8[1]} "
                 "m/s^2) | "
                 f"{res['health_guidance_zone']} |", ""]
        for side in ("measured", "predicted"):
            live = res.get(f"live_{side}")
            if live:
                lines.append(f"Live node ({side} seat): A(8) {live['a8']:.4f} m/s^2, VDV {live['vdv']:.4f} m/s^1.75")
        lines += ["", "![exposure](exposure.png)", ""]
        (out / "report.md").write_text("\n".join(lines))
        write_html_report(out / "report.md", f"ISO 2631-1 exposure: {Path(bag).name}")
    return res
