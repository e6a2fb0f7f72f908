"""Does a found effect hold all through the ride? Its parameters refitted over windows of the ride, as tracks.

Tyres warm up, a rider tires, a damper heats: a parameter that drifts is one value on average and another
at each moment. After the selection, the effects found are refitted together on consecutive windows of the
whole ride (``TRACK_WINDOWS`` of them, at least ``MIN_WINDOW_S`` long; each window's own warm-up left out,
its first ``FIT_SPAN_S`` fitted and corrected for input noise as the whole ride's fit is), each window
with its 95 % intervals. A parameter *drifts* when its values
differ from their weighted mean by more than their intervals allow (chi-squared, p < ``DRIFT_ALPHA``) and by
``MIN_DRIFT`` of it at least; its trend per hour is given with an interval. This is also how a long ride's
diagnosis uses all of it: the selection fits 60 s and judges the held-out rest, the tracks span every window.
With an element law among the effects (a damper that heats), each window fits them as the whole ride's are
finalised: one at a time with the others in the model (a piecewise law makes a joint finite-difference
Jacobian rough), the laws corrected for input noise too; on the window's whole fit span, not the 30 s the
whole ride's law is fitted on for speed (on 30 s a damper's intervals are about +-17 %).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy import linalg, stats

from moto_vib_ros.analysis.diagnose import fit_space
from moto_vib_ros.analysis.diagnose.context import Context
from moto_vib_ros.analysis.diagnose.judging import Judge
from moto_vib_ros.analysis.diagnose.refinement import (
    joint_parameter_intervals,
    refine_effect,
    refine_jointly,
    simex_correct,
    simex_correct_jointly,
)
from moto_vib_ros.analysis.diagnose.residuals import RideData, Scorer, Split, measured, predict
from moto_vib_ros.analysis.diagnose.settings import FIT_NFEV, FIT_SPAN_S, SIMEX_ACCEPTED_LAWS, WARMUP_S, DiagnosisError
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import Effect, Stage
from moto_vib_ros.recording.dataset import Ride

__all__ = ["DRIFT_ALPHA", "MIN_DRIFT", "MIN_WINDOW_S", "TRACK_WINDOWS", "ParameterTrack", "parameter_tracks"]

TRACK_WINDOWS = 6
MIN_WINDOW_S = 40.0  # a diagnosis needs 30 s of every stream together, past the alignment's margins
DRIFT_ALPHA = 0.01
MIN_DRIFT = 0.05  # a spread under 5 % of the value is no drift anyone acts on


@dataclass(frozen=True)
class ParameterTrack:
    """One fitted parameter over the ride: per window its middle [s from the ride's start], value, interval."""

    effect: str  # the effect's label
    parameter: str
    t_s: tuple[float, ...]
    value: tuple[float, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]
    p_constant: float  # chi-squared p-value of one value all through the ride
    trend_per_hour: float
    trend_interval: tuple[float, float]

    @property
    def drifts(self) -> bool:
        mean = float(np.mean(self.value))
        return self.p_constant < DRIFT_ALPHA and float(np.ptp(self.value)) > MIN_DRIFT * abs(mean)

    def to_dict(self) -> dict[str, object]:
        r = lambda x: float(f"{x:.6g}")  # noqa: E731
        return {"effect": self.effect, "parameter": self.parameter, "t_s": [round(float(t), 2) for t in self.t_s],
                "value": [r(v) for v in self.value], "low": [r(v) for v in self.low],
                "high": [r(v) for v in self.high], "p_constant": r(self.p_constant), "drifts": self.drifts,
                "trend_per_hour": r(self.trend_per_hour), "trend_interval": [r(x) for x in self.trend_interval]}


def _window_context(ride: Ride, model: Model, start_s: float, length_s: float, fs: float) -> Context:
    data = RideData(ride.window(start_s, length_s), fs)
    n = data.t.size
    warm = int(WARMUP_S * fs)
    fit = slice(warm, min(n, warm + int(FIT_SPAN_S * fs)))
    split = Split(warm, fit, slice(fit.stop, n), fit)
    scorer = Scorer(data)
    # the fits integrate and score their own span: the context's measures need reach no further
    return Context(model, data, split, scorer, measured(model, data, fit.stop), predict(model, data, fit.stop))


def _track(label: str, name: str, t: np.ndarray, x: np.ndarray, lo: np.ndarray, hi: np.ndarray, sd: np.ndarray
           ) -> ParameterTrack:
    sd = np.maximum(sd, 1e-12 * np.maximum(np.abs(x), 1e-300))
    w = 1 / sd**2
    mean = float(np.sum(w * x) / np.sum(w))
    chi2 = float(np.sum(((x - mean) / sd) ** 2))
    p = float(stats.chi2.sf(chi2, x.size - 1)) if x.size > 1 else 1.0
    # weighted least squares of value on time, its slope's interval from the same weights
    tc = t - float(np.sum(w * t) / np.sum(w))
    slope = float(np.sum(w * tc * x) / np.sum(w * tc**2)) if x.size > 1 else 0.0
    s_sd = 1 / math.sqrt(float(np.sum(w * tc**2))) if x.size > 1 else math.inf
    hour = 3600.0
    return ParameterTrack(label, name, tuple(t), tuple(x), tuple(lo), tuple(hi), p, slope * hour,
                          ((slope - 1.96 * s_sd) * hour, (slope + 1.96 * s_sd) * hour))


def _fitted_on_window(ctx: Context, current: tuple[Effect, ...]) -> tuple[tuple[Effect, ...], np.ndarray | None, float]:
    """``(fitted forms, covariance of their input-noise correction, span [s])`` of the effects on one window:
    refitted together and corrected jointly; with an element law among them, each with the others in the
    model (as :mod:`.finalise` does for the whole ride)."""
    forms = tuple(fit_space.fitted_form(e) for e in current)
    span_s = (ctx.split.fit.stop - ctx.split.fit.start) / ctx.data.fs  # the window's whole fit span
    if not any(e.stage is Stage.ELEMENT for e in forms):
        fitted = refine_jointly(ctx, forms, span_s)
        fitted, extra = simex_correct_jointly(ctx, fitted, span_s)  # as the whole ride's: input noise corrected
        return fitted, extra, span_s
    fitted = list(forms)

    def others(i: int) -> Context:
        return replace(ctx, model=ctx.model.with_effects(*fitted[:i], *fitted[i + 1:]))

    for i, eff in enumerate(fitted):
        fitted[i] = refine_effect(others(i), eff, span_s, max_nfev=FIT_NFEV)
    extras = []
    for i, eff in enumerate(fitted):
        c, ex = simex_correct(others(i), eff, span_s, element_laws=SIMEX_ACCEPTED_LAWS)
        ok = ex is not None and Judge.in_bounds(c)
        fitted[i] = c if ok else eff
        extras.append(ex if ok else np.zeros((fit_space.vector(eff).size,) * 2))
    return tuple(fitted), linalg.block_diag(*extras), span_s


def parameter_tracks(ride: Ride, base: Model, added: tuple[Effect, ...], fs: float) -> list[ParameterTrack]:
    """Tracks of every fitted parameter of ``added`` (the effects found, on top of ``base``) over the ride."""
    if not added:
        return []
    t0, t1 = ride.span_s  # [s after the ride's start]: a part of a ride starts later
    n = min(TRACK_WINDOWS, int((t1 - t0) // MIN_WINDOW_S))
    if n < 2:
        return []
    length = (t1 - t0) / n
    rows: list[tuple[float, list[tuple[float, float, float, float]]]] = []
    current = added
    for i in range(n):
        try:
            ctx = _window_context(ride, base, t0 + i * length, length, fs)
        except DiagnosisError:
            continue  # a window some stream does not cover: no point there
        fitted, extra, span_s = _fitted_on_window(ctx, current)
        ivs = joint_parameter_intervals(ctx, fitted, span_s, extra)
        vals = [(float(v), float(a), float(b), float(e)) for iv in ivs
                for v, a, b, e in zip(iv.value, iv.low, iv.high, iv.sd(), strict=True)]
        rows.append((t0 + i * length + WARMUP_S + 0.5 * span_s, vals))
        current = tuple(fit_space.with_fitted(e, f, ctx.data.speed) for e, f in zip(current, fitted, strict=True))
        del ctx  # a window's streams and splines (~80 MB of an hour's ride) freed before the next is read
    if len(rows) < 2:
        return []
    names = [(e.label, k) for e in added for k in fit_space.fitted_parameters(fit_space.fitted_form(e))]
    t = np.array([r[0] for r in rows])
    out = []
    for j, (label, k) in enumerate(names):
        x, lo, hi, sd = (np.array([r[1][j][c] for r in rows]) for c in range(4))
        out.append(_track(label, k, t, x, lo, hi, sd))
    return out
