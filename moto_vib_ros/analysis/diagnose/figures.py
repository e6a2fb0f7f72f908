"""Figures of a diagnosis (matplotlib lives in figure modules only)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display on the machines this runs on
import matplotlib.pyplot as plt
import numpy as np
from scipy import signal

from moto_vib_ros.analysis.diagnose import fit_space
from moto_vib_ros.analysis.diagnose.classify import noise_only_residual_psd
from moto_vib_ros.analysis.diagnose.result import DiagnosisResult
from moto_vib_ros.analysis.diagnose.settings import BAND_HZ
from moto_vib_ros.analysis.validate import model_magnitude
from moto_vib_ros.model.regimes import regimes

UNITS = {"seat": "m/s^2", "head": "m/s^2", "force": "N"}  # the measured outputs' units
# "before" wide and pale under a narrow "after": both stay visible where the effect changes nothing
BEFORE = {"lw": 2.6, "alpha": 0.45}
AFTER = {"lw": 1.0}


def _saved(fig: plt.Figure, out: Path, name: str) -> str:
    """``fig`` laid out, written to ``out / name`` and closed; its name."""
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return name


def diagnosis_figures(result: DiagnosisResult, out: Path) -> list[str]:
    """Residual spectra, curves, the fitted effects' contribution and the parameters' tracks before/after, as
    PNGs in ``out``: the names of those drawn (no contribution when nothing was fitted)."""
    files = [residual_spectra_figure(result, out), curves_figure(result, out)]
    if result.rounds:
        files.append(contribution_figure(result, out))
    if result.tracks:
        files.append(tracks_figure(result, out))
    return [f for f in files if f is not None]


def residual_spectra_figure(result: DiagnosisResult, out: Path) -> str:
    """Each comparison's residual PSD on the held-out part before and after, with the noise floor it is judged by."""
    before, after = result.base_ctx, result.final_ctx
    d = after.data
    keys = list(before.pred)
    fig, axes = plt.subplots(len(keys), 1, figsize=(8, 2.4 * len(keys)), squeeze=False)
    hold = after.split.hold
    for ax, k in zip(axes[:, 0], keys, strict=True):
        out_k = k.output
        for ctx, label, style in ((before, "before", BEFORE), (after, "after", AFTER)):
            r = (ctx.meas[out_k] - ctx.pred[k])[hold]
            f, S = signal.welch(r, d.fs, nperseg=int(8 * d.fs))
            ax.loglog(f[1:], S[1:], label=f"residual {label}", **style)
        f, S = signal.welch(before.meas[out_k][hold], d.fs, nperseg=int(8 * d.fs))
        ax.loglog(f[1:], S[1:], "k:", label="measured")
        floor = noise_only_residual_psd(regimes(result.final_model)[0].model, d, k.path, out_k)
        if floor is not None:  # what the classification judges the residual against
            ax.loglog(f[1:], floor(f[1:]), color="0.4", lw=0.8, ls="--", label="noise floor (sensors alone)")
        ax.set_xlim(*BAND_HZ)  # the analysis band: nothing outside it is fitted or judged
        ax.set_ylabel(f"{k} PSD [({UNITS[out_k]})²/Hz]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel(f"frequency [Hz] (held-out part, analysis band {BAND_HZ[0]:g}–{BAND_HZ[1]:g} Hz)")
    fig.suptitle("Residual spectra before / after the fitted effects")
    return _saved(fig, out, "residual_spectra.png")


def curves_figure(result: DiagnosisResult, out: Path) -> str | None:
    """STH and AM of the (equivalent linear) model before and after against the measured curves (at the final
    model's true sample times, as its curve errors were scored); ``None`` when the ride has none."""
    curves = result.measured_curves
    if not curves:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, q in zip(axes, ("sth", "am"), strict=True):
        est = curves.get(q)
        if est is None:
            continue
        ff = np.geomspace(BAND_HZ[0], BAND_HZ[1], 200)
        ax.plot(est.freq_hz, est.magnitude, "ko", ms=3, label="measured (H1, the final model's sample times)")
        for m, label, style in ((result.model_in, "model before", BEFORE),
                                (result.final_model, "model after", AFTER)):
            parts = regimes(m)
            for part in parts:  # a model that changes during the ride: one curve per regime
                ax.plot(ff, model_magnitude(part.model, q, ff), **style,
                        label=label if len(parts) == 1 else f"{label}, {part.label}")
        ax.set_xscale("log")
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel({"sth": "|STH| [-]", "am": "|AM| [kg]"}[q])
        ax.grid(True, which="both", alpha=0.3)
        ax.set_title(q.upper())
        ax.legend(fontsize=7)
    return _saved(fig, out, "curves_before_after.png")


def contribution_figure(result: DiagnosisResult, out: Path) -> str:
    """Five held-out seconds of the first comparison: measured, and the model before and after the effects."""
    before, after = result.base_ctx, result.final_ctx
    d, hold = after.data, after.split.hold
    keys = list(before.pred)
    k = keys[0]
    out_k = k.output
    n = int(5 * d.fs)
    sl = slice(hold.start, hold.start + n)
    fig, ax = plt.subplots(figsize=(8, 3))
    ax.plot(d.t[sl] - d.t[0], before.meas[out_k][sl], "k", lw=0.6, label="measured")
    ax.plot(d.t[sl] - d.t[0], before.pred[k][sl], label="model before", **BEFORE)
    ax.plot(d.t[sl] - d.t[0], after.pred[k][sl], label="model after", **AFTER)
    ax.set_xlabel("time since start [s]")
    ax.set_ylabel(f"{k}, dynamic [{UNITS[out_k]}]")
    ax.set_title("Fitted effect: " + ", ".join(r.effect.name + (f" from {r.from_s:g} s" if r.from_s else "")
                                               for r in result.rounds))
    ax.legend(fontsize=7)
    return _saved(fig, out, "fitted_effect.png")


def tracks_figure(result: DiagnosisResult, out: Path) -> str:
    """Each found parameter against ride time, per window with its 95 % interval and the whole ride's value."""
    tracks = result.tracks
    fig, axes = plt.subplots(len(tracks), 1, figsize=(8, 1.9 * len(tracks) + 0.6), sharex=True, squeeze=False)
    found = {(r.effect.label, k): float(getattr(r.effect, k)) for r in result.rounds
             for k in fit_space.fitted_parameters(fit_space.fitted_form(r.effect))}
    units = {(r.effect.label, k): p.unit for r in result.rounds for k, p in r.effect.PARAMETERS.items()}
    for ax, tr in zip(axes[:, 0], tracks, strict=True):
        t, x = np.array(tr.t_s), np.array(tr.value)
        ax.errorbar(t, x, yerr=[x - np.array(tr.low), np.array(tr.high) - x], fmt="o", ms=4, capsize=3,
                    label="per window, 95 %")
        if (tr.effect, tr.parameter) in found:
            ax.axhline(found[(tr.effect, tr.parameter)], color="0.5", lw=0.8, ls="--", label="whole ride")
        ax.set_ylabel(f"{tr.parameter} [{units.get((tr.effect, tr.parameter), '-')}]", fontsize=8)
        ax.set_title(f"{tr.effect}: {'drifts' if tr.drifts else 'constant'} (p = {tr.p_constant:.2g})", fontsize=8)
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel("time since the ride's start [s]")
    return _saved(fig, out, "tracks.png")


