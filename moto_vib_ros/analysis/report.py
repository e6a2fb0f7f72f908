"""``moto-vib report BAG --out DIR``: what a recorded session shows - predicted vs measured, the
running STH/AM against the model's analytic curves, the residual NRMSE - as PNG figures (the same
views as the Foxglove layout in ``config/foxglove_layout.json``), ``report.md`` and ``report.json``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.html_report import write_html_report
from moto_vib_ros.analysis.validate import validation_grid
from moto_vib_ros.dsp.plausibility import IMU_TOPICS, MODEL_BAND_TOP_HZ
from moto_vib_ros.dynamics.frequency import goodness_of_fit, rider_responses
from moto_vib_ros.model import Model, load_model
from moto_vib_ros.outputs import json_text, output_folder
from moto_vib_ros.recording.dataset import Ride, load_bag


def _last_spectrum(ride: Ride, topic: str) -> np.ndarray | None:
    s = ride.spectra.get(topic)
    return s[-1][1] if s else None


def running_curve_check(rows: np.ndarray, analytic: np.ndarray, min_coherence: float = 0.9) -> dict[str, Any]:
    """Relative magnitude error of a running estimate against the analytic curve where coherent."""
    f, mag, _, coh = rows
    ok = coh > min_coherence
    rel = np.abs(mag[ok] / analytic[ok] - 1) if ok.any() else np.zeros(0)
    return {
        "bins": int(f.size),
        "coherent_bins": int(ok.sum()),
        "max_rel_error": float(rel.max()) if rel.size else None,
        "median_rel_error": float(np.median(rel)) if rel.size else None,
    }


# the report's sections in the order it writes them: long, each section a few lines
def make_report(bag: str | Path, out: str | Path, model: Model | None = None) -> dict[str, Any]:
    from moto_vib_ros.analysis import figures

    model = model or load_model()
    ride = load_bag(bag)
    ride.check_contract((*IMU_TOPICS, T.SEAT_FORCE, T.SPEED), MODEL_BAND_TOP_HZ,
                        "the model's band")  # the measured side is compared
    out = Path(out)
    with output_folder(out) as out:  # written whole at the end, one run at a time
        grid = validation_grid()  # the bins validate scores the model on
        analytic = rider_responses(model, grid)
        summary: dict[str, Any] = {"bag": str(bag), "model": model.name, "streams": ride.report(),
                                   "linearisation": list(analytic.linearisation),
                                   **({"segments": ride.segments_summary(), "stamp_jumps": ride.stamp_jumps,
                                       "segments_note": ride.segments_note()} if ride.segments else {}),
                                   "analytic": {"freq_hz": grid.tolist(), "sth": analytic.sth.magnitude.tolist(),
                                                "am": analytic.am.magnitude.tolist()}}
        s = ride.streams
        g = model.gravity

        # 1. Predicted vs measured, a 4 s window in the middle of the ride.
        pairs = [("seat acceleration [m/s^2]", T.PRED_SEAT_ACCEL, T.IMU_SEAT, g),
                 ("head acceleration [m/s^2]", T.PRED_HEAD_ACCEL, T.IMU_HEAD, g),
                 ("seat force, dynamic [N]", T.PRED_SEAT_FORCE, T.SEAT_FORCE, None)]
        have = [p for p in pairs if p[1] in s]
        if have:
            t_ref = s[have[0][1]].t
            mid = 0.5 * (t_ref[0] + t_ref[-1])
            panels = []
            for label, pred, meas, offset in have:
                p = s[pred]
                w = (p.t >= mid - 2) & (p.t <= mid + 2)
                measured = None
                if meas in s:
                    m = s[meas]
                    mv = m.v - (offset if offset is not None else np.mean(m.v))
                    wm = (m.t >= mid - 2) & (m.t <= mid + 2)
                    measured = (f"measured {meas}", m.t[wm] - t_ref[0], mv[wm])
                panels.append((label, (f"predicted {pred}", p.t[w] - t_ref[0], p.v[w]), measured))
            figures.plot_predicted_vs_measured(panels, out / "predicted_vs_measured.png")

        # 2. Running STH / AM, model side and measured side, vs the analytic curves.
        checks: dict[str, Any] = {}
        dense = rider_responses(model, np.geomspace(0.4, 25, 300))
        running: dict[tuple[str, str], np.ndarray] = {}
        for q in ("sth", "am"):
            for side in ("model", "measured"):
                rows = _last_spectrum(ride, T.SPECTRUM_TOPICS[(q, side)])
                if rows is None:
                    continue
                running[(q, side)] = rows
                analytic_rows = getattr(rider_responses(model, rows[0]), q).magnitude
                chk = running_curve_check(rows, analytic_rows)
                if side == "measured" and rows[0].size >= 3:
                    coherent = rows[3] > 0.5
                    if coherent.sum() >= 3:
                        chk["eps_eq18_model_vs_measured"] = goodness_of_fit(rows[1][coherent], analytic_rows[coherent])
                checks[f"{q}_{side}"] = chk
        figures.plot_running_spectra(dense, model.name, running, out / "running_sth_am.png")
        summary["running_spectra"] = checks

        # 3. Running residual NRMSE.
        nr = ride.vector3.get(T.RESID_NRMSE)
        if nr is not None and nr[0].size:
            t, v = nr
            figures.plot_residual_nrmse(t - t[0], v, out / "residual_nrmse.png")
            summary["final_nrmse"] = {"seat": float(v[-1, 0]), "head": float(v[-1, 1]), "force": float(v[-1, 2])}

        (out / "report.json").write_text(json_text(summary))
        (out / "report.md").write_text(_markdown(summary, {p.name for p in out.glob("*.png")}))
        write_html_report(out / "report.md", f"Session report: {Path(str(summary.get('bag', out))).name}")
    return summary


def _markdown(s: dict[str, Any], figures: set[str]) -> str:
    lines = [f"# moto_vib session report: `{s['bag']}`", "", f"Model: `{s['model']}`", "",
             *([s["segments_note"], ""] if s.get("segments_note") else []),
             *[f"Linearised for the analytic curves: {note}" for note in s.get("linearisation", [])], "",
             "| topic | samples | rate [Hz] | gaps |", "|---|---|---|---|"]
    for topic, st in s["streams"].items():
        lines.append(f"| `{topic}` | {st['samples']} | {st['rate_hz']:.1f} | {st['gaps']} |")
    lines += ["", "## Running spectra vs the analytic curves (bins with coherence > 0.9)", "",
              "| estimate | coherent bins | max rel. error | median rel. error | eps (eq. 18) |",
              "|---|---|---|---|---|"]
    for k, c in s.get("running_spectra", {}).items():
        fmt = (lambda x: "-" if x is None else f"{x:.3f}")  # noqa: E731
        lines.append(f"| {k} | {c['coherent_bins']}/{c['bins']} | {fmt(c['max_rel_error'])} | "
                     f"{fmt(c['median_rel_error'])} | {fmt(c.get('eps_eq18_model_vs_measured'))} |")
    if "final_nrmse" in s:
        n = s["final_nrmse"]
        lines += ["", f"Final running NRMSE (measured - predicted): seat {n['seat']:.3f}, head {n['head']:.3f}, "
                      f"force {n['force']:.3f}"]
    for alt, name in (("predicted vs measured", "predicted_vs_measured.png"), ("running STH and AM",
                      "running_sth_am.png"), ("residual NRMSE", "residual_nrmse.png")):
        if name in figures:  # only what was drawn: a ride without the node's outputs has fewer
            lines += ["", f"![{alt}]({name})"]
    return "\n".join([*lines, ""])
