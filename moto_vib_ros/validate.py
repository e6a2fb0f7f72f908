"""``moto-vib validate BAG --out DIR``: measured STH, AM, DPMI of a ride against the model and against
reference curves, with the goodness of fit of eq. (18).

Measured curves are H1 estimates (``spectra.h1_estimate``) with coherence: STH = head / seat
acceleration, AM = dynamic seat force / seat acceleration, DPMI = j w AM (eq. 17). The streams, each
at its own rate, are low-passed (zero-phase Butterworth at 0.4 of the common rate, the same filter on
every stream so it cancels from the ratios) and interpolated by ``header.stamp`` onto one uniform grid.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from scipy import signal

from . import topics as T
from .dataset import Ride, load_bag
from .frequency import FrequencyResponse, goodness_of_fit, rider_responses
from .model import Model, load_model
from .nonlinear import equivalent_linear_model, stamp_offsets
from .reference import Reference, ReferenceCurve, load_reference
from .spectra import TransferEstimate, h1_estimate, log_band_grid

COMMON_RATE_HZ = 200.0


def aligned_signals(ride: Ride, topics: list[str], rate_hz: float = COMMON_RATE_HZ,
                    gravity: float = 9.80665) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The topics' values on one uniform time grid over their common span (IMU gravity removed)."""
    missing = [t for t in topics if t not in ride.streams]
    if missing:
        raise ValueError(f"{ride.path}: missing topic(s) {', '.join(missing)}; expected {', '.join(topics)}")
    t0 = max(ride.streams[t].t[0] for t in topics)
    t1 = min(ride.streams[t].t[-1] for t in topics)
    if t1 - t0 < 10.0:
        raise ValueError(f"{ride.path}: the topics overlap for {max(t1 - t0, 0):.1f} s; expected at least 10 s")
    grid = np.arange(t0, t1, 1.0 / rate_hz)
    out = {}
    for topic in topics:
        s = ride.streams[topic]
        v = s.v - (gravity if s.msgtype == "sensor_msgs/msg/Imu" else 0.0)
        fs = s.rate_hz
        if fs > 2.5 * rate_hz:  # anti-alias before interpolating onto the coarser grid
            sos = signal.butter(4, 0.4 * rate_hz, fs=fs, output="sos")
            v = signal.sosfiltfilt(sos, v)
        out[topic] = np.interp(grid, s.t, v)
    return grid, out


def measured_curves(ride: Ride, centres: np.ndarray, window_s: float = 8.0) -> dict[str, TransferEstimate]:
    curves: dict[str, TransferEstimate] = {}
    if T.IMU_SEAT in ride.streams and T.IMU_HEAD in ride.streams:
        _, sig = aligned_signals(ride, [T.IMU_SEAT, T.IMU_HEAD])
        curves["sth"] = h1_estimate(sig[T.IMU_SEAT], sig[T.IMU_HEAD], COMMON_RATE_HZ, centres, window_s)
    if T.IMU_SEAT in ride.streams and T.SEAT_FORCE in ride.streams:
        _, sig = aligned_signals(ride, [T.IMU_SEAT, T.SEAT_FORCE])
        am = h1_estimate(sig[T.IMU_SEAT], sig[T.SEAT_FORCE], COMMON_RATE_HZ, centres, window_s)
        curves["am"] = am
        curves["dpmi"] = TransferEstimate(am.freq_hz, 1j * 2 * np.pi * am.freq_hz * am.h, am.coherence, am.n_averages)
    return curves


def validate(bag: str | Path, model: Model | None = None, references: list[Reference] | None = None,
             centres: np.ndarray | None = None, min_coherence: float = 0.8) -> dict[str, Any]:
    """Measured vs model vs references for every quantity the bag allows; eps of eq. (18)."""
    model = model or load_model()
    references = references or []
    centres = log_band_grid(0.5, 20.0, 30) if centres is None else centres
    ride = load_bag(bag, [T.IMU_SEAT, T.IMU_HEAD, T.SEAT_FORCE])
    for topic, off in stamp_offsets(model).items():  # sensor_time_offset effects: true time = stamp - offset
        if topic in ride.streams:
            ride.streams[topic].t = ride.streams[topic].t - off
    model = equivalent_linear_model(model)  # curves are linear: effects enter by their linear equivalent
    meas = measured_curves(ride, centres)
    if not meas:
        raise ValueError(f"{bag}: needs /imu/seat with /imu/head (STH) and/or /seat/force (AM, DPMI)")
    result: dict[str, Any] = {"bag": str(bag), "model": model.name, "min_coherence": min_coherence,
                              "quantities": {}}
    for q, est in meas.items():
        ok = est.coherence >= min_coherence
        model_at = np.abs(getattr(rider_responses(model, est.freq_hz), q).value)
        entry: dict[str, Any] = {
            "freq_hz": est.freq_hz.tolist(), "measured_magnitude": np.nan_to_num(est.magnitude).tolist(),
            "measured_phase_deg": np.nan_to_num(est.phase_deg).tolist(), "coherence": est.coherence.tolist(),
            "model_magnitude": model_at.tolist(), "coherent_bins": int(ok.sum()),
            "eps_model_vs_measured": goodness_of_fit(est.magnitude[ok], model_at[ok]) if ok.sum() >= 3 else None,
            "references": {},
        }
        for ref in references:
            c = ref.curves.get(q)
            if c is None:
                continue
            model_ref = np.abs(getattr(rider_responses(model, c.freq_hz), q).value)
            meas_ref = np.interp(c.freq_hz, est.freq_hz, est.magnitude, left=np.nan, right=np.nan)
            inside = np.isfinite(meas_ref)
            entry["references"][ref.label] = {
                "points": int(c.freq_hz.size),
                "eps_model_vs_reference": goodness_of_fit(c.magnitude, model_ref) if c.freq_hz.size >= 3 else None,
                "eps_measured_vs_reference": goodness_of_fit(c.magnitude[inside], meas_ref[inside])
                if inside.sum() >= 3 else None,
                "provenance": ref.provenance[:3],
            }
        result["quantities"][q] = entry
    return result


def make_validation_report(bag: str | Path, out: str | Path, model: Model | None = None,
                           reference_paths: list[str] | None = None) -> dict[str, Any]:
    from .figures import plot_response

    model = model or load_model()
    refs = [load_reference(p) for p in (reference_paths or [])]
    res = validate(bag, model, refs)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    f_dense = np.geomspace(0.5, 20, 300)
    dense = rider_responses(model, f_dense)
    lines = [f"# Validation: `{bag}` against model `{model.name}`", "",
             "| quantity | coherent bins | eps model vs measured (eq. 18) | references: eps model / measured |",
             "|---|---|---|---|"]
    for q, e in res["quantities"].items():
        f = np.array(e["freq_hz"])
        ok = np.array(e["coherence"]) >= res["min_coherence"]
        h = np.array(e["measured_magnitude"]) * np.exp(1j * np.radians(e["measured_phase_deg"]))
        measured = FrequencyResponse(f[ok], h[ok], name=q)
        ref_like = Reference("measured", f"measured (H1, coherence >= {res['min_coherence']})")
        ref_like.curves[q] = ReferenceCurve(q, measured.freq_hz, measured.magnitude, measured.phase_deg)
        plot_response(q, [(f"model: {model.name}", getattr(dense, q))], [ref_like, *refs], out / f"{q}.png",
                      title_suffix=" - validation")
        eps = e["eps_model_vs_measured"]
        def fmt(x: float | None) -> str:
            return "- (< 3 points)" if x is None else f"{x:.4f}"

        refs_txt = "; ".join(f"{k}: {fmt(v['eps_model_vs_reference'])} / {fmt(v['eps_measured_vs_reference'])}"
                             for k, v in e["references"].items()) or "-"
        lines.append(f"| {q.upper()} | {e['coherent_bins']}/{f.size} | {'-' if eps is None else f'{eps:.4f}'} | "
                     f"{refs_txt} |")
    lines += ["", *[f"![{q}]({q}.png)" for q in res["quantities"]], ""]
    (out / "validation.json").write_text(json.dumps(res, indent=2, default=float))
    (out / "report.md").write_text("\n".join(lines))
    return res
