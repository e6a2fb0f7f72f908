"""``moto-vib validate BAG --out DIR``: measured STH, AM, DPMI of a ride against the model and against
reference curves, with the goodness of fit of eq. (18).

Measured curves are H1 estimates (``spectra.h1_estimate``) with coherence: STH = head / seat
acceleration, AM = dynamic seat force / seat acceleration, DPMI = j w AM (eq. 17). The streams, each
at its own rate, are put on one uniform grid by the shared aligner
(:class:`~moto_vib_ros.analysis.alignment.AlignedRide`: the same anti-alias filter on every stream,
so it cancels from the ratios), at the true sample times the model's input stage gives their stamps.
The model curve is the model's realisation (:func:`~moto_vib_ros.dynamics.frequency.rider_responses`:
linear effects exact, element effects by their named equivalent linearisation, listed in the output).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.alignment import AlignedRide, AlignmentError
from moto_vib_ros.analysis.html_report import write_html_report
from moto_vib_ros.analysis.reference import Reference, load_reference
from moto_vib_ros.dsp.plausibility import MODEL_BAND_TOP_HZ
from moto_vib_ros.dsp.response import FrequencyResponse
from moto_vib_ros.dsp.spectra import h1_estimate, log_band_grid
from moto_vib_ros.dynamics.frequency import RiderResponses, goodness_of_fit, rider_responses
from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.model import Model, load_model
from moto_vib_ros.model.realisation import InputTransform
from moto_vib_ros.model.regimes import regimes
from moto_vib_ros.outputs import json_text, output_folder
from moto_vib_ros.recording.dataset import Ride, load_bag

COMMON_RATE_HZ = 200.0
PAIRS = {"sth": (T.IMU_SEAT, T.IMU_HEAD), "am": (T.IMU_SEAT, T.SEAT_FORCE)}
UNITS = {"sth": "-", "am": "kg"}


VALIDATION_BINS = 30  # log-spaced bins of the model's band the measured curves are estimated and scored on


def validation_grid() -> np.ndarray:
    """The bin centres [Hz] of validate's measured curves: :data:`VALIDATION_BINS` over the model's band."""
    return log_band_grid(*T.MODEL_BAND_HZ, VALIDATION_BINS)


def measured_curves(ride: Ride, centres: np.ndarray, window_s: float = 8.0,
                    inputs: InputTransform | None = None) -> dict[str, FrequencyResponse]:
    """H1 estimates of STH, AM and DPMI from the measured streams (those the ride has), as the true streams
    give them when ``inputs`` (the model's input stage) says how the sensors read (stamps, gains, filters)."""
    curves: dict[str, FrequencyResponse] = {}
    errors: list[AlignmentError] = []
    for q, (x, y) in PAIRS.items():
        if x not in ride.streams or y not in ride.streams:
            continue
        try:
            al = AlignedRide(ride, COMMON_RATE_HZ, [x, y], required=[x, y], min_samples=16)
        except AlignmentError as exc:
            errors.append(exc)
            continue
        at = (lambda tp, al=al: al.at(tp)) if inputs is None else (lambda tp, al=al: al.true(tp, inputs))
        est = h1_estimate(at(x), at(y), COMMON_RATE_HZ, centres, window_s)
        value = est.value  # the sensors' filters divided out: y reads H_y y_true, x reads H_x x_true
        if inputs is not None and (inputs.filters(x) or inputs.filters(y)):
            value = value * inputs.filter_response(x, est.freq_hz) / inputs.filter_response(y, est.freq_hz)
        curves[q] = FrequencyResponse(est.freq_hz, value, UNITS[q], q, est.coherence, est.n_averages)
        del al, at  # an hour's pair on the grid (~100 MB) freed before the next pair is put there
    if not curves and errors:
        raise errors[0]
    if "am" in curves:
        curves["dpmi"] = curves["am"].times_jw("N s/m", "dpmi")
    return curves


def validate(bag: str | Path, model: Model | None = None, references: list[Reference] | None = None,
             centres: np.ndarray | None = None, min_coherence: float = 0.8) -> dict[str, Any]:
    """Measured vs model vs references for every quantity the bag allows; eps of eq. (18). A model whose
    effects change during the ride (:mod:`~moto_vib_ros.model.regimes`) is scored part by part: each
    regime's stretch of the ride against that regime's model, under ``regimes``."""
    model = model or load_model()
    references = references or []
    centres = validation_grid() if centres is None else centres
    ride = load_bag(bag, [T.IMU_SEAT, T.IMU_HEAD, T.SEAT_FORCE])
    ride.check_contract((T.IMU_SEAT, T.IMU_HEAD, T.SEAT_FORCE), MODEL_BAND_TOP_HZ, "the model's band")
    parts = regimes(model)
    result: dict[str, Any] = {"bag": str(bag), "model": model.name, "min_coherence": min_coherence}
    if ride.segments:  # stamp jumps: the longest time-line segment is scored, the others named
        result.update(segments=ride.segments_summary(), stamp_jumps=ride.stamp_jumps,
                      segments_note=ride.segments_note())
    if len(parts) == 1:
        result.update(_scored(ride, model, references, centres, min_coherence, str(bag)))
        return result
    result["regimes"] = []
    for part in parts:
        where = f"{bag}, the regime from {part.label}"
        duration = None if math.isinf(part.end_s) else part.end_s - part.start_s
        scored = _scored(ride.window(part.start_s, duration), part.model, references, centres, min_coherence, where)
        result["regimes"].append({"from_s": part.start_s, "until_s": None if duration is None else part.end_s,
                                  "effects": [e.label for e in part.model.effects], **scored})
    return result


def _scored(ride: Ride, model: Model, references: list[Reference], centres: np.ndarray, min_coherence: float,
            where: str) -> dict[str, Any]:
    """``linearisation`` and ``quantities`` of :func:`validate` for one (time-invariant) model."""
    try:
        meas = measured_curves(ride, centres, inputs=InputTransform(model))
    except AlignmentError as exc:
        raise MotoVibError(f"{where}: {exc}") from None
    if not meas:
        raise MotoVibError(f"{where}: needs /imu/seat with /imu/head (STH) and/or /seat/force (AM, DPMI)")
    curves = rider_responses(model, centres)
    result: dict[str, Any] = {"linearisation": list(curves.linearisation), "quantities": {}}
    for q, est in meas.items():
        ok = est.coherent(min_coherence)
        model_at = model_magnitude(model, q, est.freq_hz)
        entry: dict[str, Any] = {
            "freq_hz": est.freq_hz.tolist(), "measured_magnitude": np.asarray(est.magnitude).tolist(),
            "measured_phase_deg": np.asarray(est.phase_deg).tolist(),  # NaN: null, never 0
            "coherence": np.asarray(est.coherence).tolist(),
            "model_magnitude": model_at.tolist(), "coherent_bins": int(ok.sum()),
            "eps_model_vs_measured": goodness_of_fit(est.magnitude[ok], model_at[ok]) if ok.sum() >= 3 else None,
            "references": {},
        }
        for ref in references:
            c = ref.curves.get(q)
            if c is None:
                continue
            model_ref = model_magnitude(model, q, c.freq_hz)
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


def model_magnitude(model: Model, quantity: str, freq_hz: np.ndarray) -> np.ndarray:
    """|STH|, |AM| or |DPMI| of the model's realisation at ``freq_hz`` (the curve every command draws)."""
    return getattr(rider_responses(model, freq_hz), quantity).magnitude


def model_curves(model: Model, f_min: float = 0.5, f_max: float = 20.0, n: int = 300) -> RiderResponses:
    """The model's dense curves for figures (the same realisation :func:`validate` scores)."""
    return rider_responses(model, np.geomspace(f_min, f_max, n))


def make_validation_report(bag: str | Path, out: str | Path, model: Model | None = None,
                           reference_paths: list[str] | None = None) -> dict[str, Any]:
    model = model or load_model()
    refs = [load_reference(p) for p in (reference_paths or [])]
    res = validate(bag, model, refs)
    out = Path(out)
    with output_folder(out) as out:  # written whole at the end, one run at a time
        lines = [f"# Validation: `{bag}` against model `{model.name}`", ""]
        if res.get("segments_note"):
            lines += [res["segments_note"], ""]
        if "regimes" not in res:
            lines += _report_section(res, model, refs, res["min_coherence"], out, "")
        else:
            lines += ["The model's effects change during the ride: each part is scored against its own model.", ""]
            for i, (part, entry) in enumerate(zip(regimes(model), res["regimes"], strict=True)):
                effects = ", ".join(entry["effects"]) or "the model's own"
                lines += [f"## From {part.label}: {effects}", ""]
                lines += _report_section(entry, part.model, refs, res["min_coherence"], out, f"_regime{i + 1}")
        write_curves_csv(res, out / "curves.csv")
        (out / "validation.json").write_text(json_text(res))
        (out / "report.md").write_text("\n".join(lines))
        write_html_report(out / "report.md", f"Validation: {Path(bag).name}")
    return res


def _report_section(scored: dict[str, Any], model: Model, refs: list[Reference], min_coherence: float, out: Path,
                    suffix: str) -> list[str]:
    """The table and figures (``<quantity><suffix>.png``) of one model's scores."""
    from moto_vib_ros.analysis.figures import plot_response

    dense = model_curves(model)
    lines: list[str] = []
    if dense.linearisation:
        lines += ["Nonlinear effects enter the model curves by their equivalent linearisation:", "",
                  *[f"- {note}" for note in dense.linearisation], ""]
    lines += ["| quantity | coherent bins | eps model vs measured (eq. 18) | references: eps model / measured |",
              "|---|---|---|---|"]

    def fmt(x: float | None) -> str:
        return "- (< 3 points)" if x is None else f"{x:.4f}"

    for q, e in scored["quantities"].items():
        f = np.array(e["freq_hz"])
        ok = np.array(e["coherence"]) >= min_coherence
        h = np.array(e["measured_magnitude"]) * np.exp(1j * np.radians(e["measured_phase_deg"]))
        measured = Reference("measured", f"measured (H1, coherence >= {min_coherence})")
        measured.curves[q] = FrequencyResponse(f[ok], h[ok], name=q)
        eps = e["eps_model_vs_measured"]
        plot_response(q, [(f"model: {model.name}", getattr(dense, q))], [measured, *refs], out / f"{q}{suffix}.png",
                      title_suffix=" - validation" + ("" if eps is None else f", ε (eq. 18) = {eps:.3f}"))
        refs_txt = "; ".join(f"{k}: {fmt(v['eps_model_vs_reference'])} / {fmt(v['eps_measured_vs_reference'])}"
                             for k, v in e["references"].items()) or "-"
        lines.append(f"| {q.upper()} | {e['coherent_bins']}/{f.size} | {'-' if eps is None else f'{eps:.4f}'} | "
                     f"{refs_txt} |")
    return [*lines, "", *[f"![{q}]({q}{suffix}.png)" for q in scored["quantities"]], ""]


CURVE_COLUMNS = ("quantity", "unit", "freq_hz", "measured_magnitude", "measured_phase_deg", "coherence", "coherent",
                 "model_magnitude")


def write_curves_csv(result: dict[str, Any], path: Path) -> None:
    """:func:`validate`'s curves as one long table: a row per quantity and frequency (H1 estimate, its
    coherence and whether it counts for eps, the model's magnitude); pandas reads it as it is. With regimes,
    a first column ``from_s`` says which part of the ride a row is of."""
    parts = result.get("regimes")
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow((("from_s",) if parts else ()) + CURVE_COLUMNS)
        for part in parts or [result]:
            lead = [f"{part['from_s']:g}"] if parts else []
            for q, e in part["quantities"].items():
                for f, m, ph, coh, mod in zip(e["freq_hz"], e["measured_magnitude"], e["measured_phase_deg"],
                                              e["coherence"], e["model_magnitude"], strict=True):
                    w.writerow([*lead, q, UNITS.get(q, "N s/m"), f"{f:.10g}", f"{m:.10g}", f"{ph:.10g}",
                                f"{coh:.6g}", int(coh >= result["min_coherence"]), f"{mod:.10g}"])
