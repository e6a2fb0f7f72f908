"""The figures of the offline commands (matplotlib lives in figure modules only): frequency responses in
the style of the paper's Figures 2-4 (magnitude left, phase right), the session report's views (the
same as the Foxglove layout) and the ISO 2631-1 exposure time history."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only: no display on the machines this runs on
import matplotlib.pyplot as plt
import numpy as np

from moto_vib_ros.analysis.reference import Reference
from moto_vib_ros.dsp.response import FrequencyResponse
from moto_vib_ros.dynamics.frequency import RiderResponses

TITLES = {
    "sth": ("Seat-to-head transmissibility (eq. 12)", "|STH| [-]"),
    "am": ("Apparent mass (eq. 16)", "|AM| [kg]"),
    "dpmi": ("Driving-point mechanical impedance (eq. 17)", "|DPMI| [N s/m]"),
}


def plot_response(
    quantity: str,
    curves: Sequence[tuple[str, FrequencyResponse]],
    references: Sequence[Reference] = (),
    path: str | Path | None = None,
    title_suffix: str = "",
) -> plt.Figure:
    """Magnitude and phase panels of one quantity, model curves as lines, references as markers."""
    title, ylabel = TITLES[quantity]
    fig, (ax_m, ax_p) = plt.subplots(1, 2, figsize=(11, 4.2))
    for label, resp in curves:
        ax_m.plot(resp.freq_hz, resp.magnitude, label=label)
        ax_p.plot(resp.freq_hz, resp.phase_deg, label=label)
    markers = "osD^v<>"
    for i, ref in enumerate(references):  # one marker and colour per reference, in both panels
        c = ref.curves.get(quantity)
        if c is None:
            continue
        style = {"marker": markers[i % len(markers)], "ls": "none", "mfc": "none",
                 "color": f"C{(len(curves) + i) % 10}", "label": ref.label}
        ax_m.plot(c.freq_hz, c.magnitude, **style)
        if c.phase_deg is not None:
            ax_p.plot(c.freq_hz, c.phase_deg, **style)
    for ax in (ax_m, ax_p):
        ax.set_xlabel("Frequency [Hz]")
        ax.set_xscale("log")  # as every frequency axis of the project: the band spans decades
        ax.grid(True, which="both", alpha=0.3)
    ax_m.set_ylabel(ylabel)
    ax_p.set_ylabel("Phase [deg]")
    ax_m.legend(fontsize=8)
    fig.suptitle(title + title_suffix)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return fig


Trace = tuple[str, np.ndarray, np.ndarray]  # label, time [s], values


def plot_predicted_vs_measured(panels: Sequence[tuple[str, Trace, Trace | None]], path: str | Path) -> None:
    """One panel per quantity: ``(ylabel, predicted, measured or None)``."""
    fig, axes = plt.subplots(len(panels), 1, figsize=(11, 2.6 * len(panels)), sharex=True, squeeze=False)
    for ax, (label, pred, meas) in zip(axes[:, 0], panels, strict=True):
        if meas is not None:
            ax.plot(meas[1], meas[2], lw=0.8, color="0.55", label=meas[0])
        ax.plot(pred[1], pred[2], lw=1.0, label=pred[0])
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("time since start [s]")
    fig.suptitle("Predicted vs measured (4 s window)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_running_spectra(dense: RiderResponses, model_name: str, running: dict[tuple[str, str], np.ndarray],
                         path: str | Path) -> None:
    """Running STH/AM (rows freq, magnitude, phase, coherence) of each side against the analytic curves."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5))
    for col, q in enumerate(("sth", "am")):
        curve = getattr(dense, q)
        ax_m, ax_c = axes[0, col], axes[1, col]
        ax_m.plot(curve.freq_hz, curve.magnitude, "k-", lw=1.2, label=f"analytic ({model_name})")
        for side, style in (("model", "o"), ("measured", "s")):
            rows = running.get((q, side))
            if rows is None:
                continue
            ax_m.plot(rows[0], rows[1], style, mfc="none", label=f"running, {side} side")
            ax_c.plot(rows[0], rows[3], style + "-", mfc="none", label=side)
        ax_m.set_xscale("log")
        ax_c.set_xscale("log")
        ax_m.set_title({"sth": "Seat-to-head transmissibility", "am": "Apparent mass"}[q])
        ax_m.set_ylabel({"sth": "|STH| [-]", "am": "|AM| [kg]"}[q])
        ax_m.set_xlabel("frequency [Hz]")
        ax_m.grid(True, which="both", alpha=0.3)
        ax_c.grid(True, which="both", alpha=0.3)
        ax_c.set_ylim(0, 1.05)
        ax_c.set_ylabel("coherence")
        ax_c.set_xlabel("frequency [Hz]")
        ax_m.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_residual_nrmse(t: np.ndarray, v: np.ndarray, path: str | Path) -> None:
    """Running NRMSE (columns seat, head, force) against time since start [s]."""
    fig, ax = plt.subplots(figsize=(11, 3))
    for i, label in enumerate(("seat acceleration", "head acceleration", "seat force")):
        ax.plot(t, v[:, i], label=label)
    ax.set_xlabel("time since start [s]")
    ax.set_ylabel("running NRMSE [-]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_exposure(segments: list[tuple[np.ndarray, np.ndarray, np.ndarray]], aw_rms: float, action: float,
                  limit: float, title: str, path: str | Path, daily_exposure_h: float = 8.0) -> plt.Figure:
    """Top: weighted acceleration and its 1 s running r.m.s. (what MTVV reads). Bottom, like with like: the
    overall r.m.s. from the start (what becomes a_w) against the a_w that gives the Directive's daily
    action and limit A(8) over ``daily_exposure_h`` of riding (A(8) = a_w sqrt(T / 8 h)). ``segments`` are
    (t, a_w, running r.m.s.) of each time-line segment, put end to end."""
    fig, (ax, ax_c) = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    power, count = 0.0, 0
    for i, (t, aw, running) in enumerate(segments):
        ax.plot(t, aw, lw=0.5, color="0.6", label="weighted acceleration a_w(t) (Wk)" if i == 0 else None)
        ax.plot(t, running, lw=1.2, color="C0", label="running r.m.s. (1 s)" if i == 0 else None)
        overall = np.sqrt((power + np.cumsum(aw**2)) / (count + np.arange(1, aw.size + 1)))
        power, count = power + float(np.sum(aw**2)), count + aw.size
        ax_c.plot(t, overall, lw=1.2, color="k", label="overall r.m.s. from the start" if i == 0 else None)
        if i:
            for a in (ax, ax_c):
                a.axvline(t[0], color="0.3", lw=0.8, ls=":", label="stamp jump (segments end to end)"
                          if i == 1 and a is ax else None)
    scale = np.sqrt(8.0 / daily_exposure_h)
    ax_c.axhline(action * scale, color="orange", ls="--",
                 label=f"a_w giving the action value A(8) {action} m/s^2 over {daily_exposure_h:g} h")
    ax_c.axhline(limit * scale, color="red", ls="--",
                 label=f"a_w giving the limit value A(8) {limit} m/s^2 over {daily_exposure_h:g} h")
    ax_c.axhline(aw_rms, color="C0", lw=0.8, label=f"a_w = {aw_rms:.3f} m/s^2 (the whole ride)")
    ax_c.set_xlabel("time since start [s]")
    ax.set_ylabel("weighted acceleration [m/s^2]")
    ax_c.set_ylabel("overall r.m.s. [m/s^2]")
    ax_c.set_ylim(bottom=0)
    for a in (ax, ax_c):
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, loc="upper right")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return fig


def plot_fleet_parameters(recurring: list[dict[str, Any]], rides: list[dict[str, Any]], path: str | Path) -> None:
    """The spread over a fleet of every recurring effect's parameters: one panel each, a point per ride
    (with its 95 % interval), the median as a line."""
    panels = [(r, p) for r in recurring for p in r["parameters"]][:12]
    cols = min(3, len(panels))
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False)
    for ax, (r, p) in zip(axes.flat, panels, strict=False):
        values, lows, highs = [], [], []
        for ride in rides:
            for e in ride["effects"]:
                if e["name"] == r["name"] and e["target"] == r["target"] and p in e["parameters"]:
                    v = float(e["parameters"][p])
                    lo, hi = e.get("intervals", {}).get(p, [v, v])
                    values.append(v)
                    lows.append(v - lo)
                    highs.append(hi - v)
        x = np.arange(len(values))
        ax.errorbar(x, values, yerr=[lows, highs], fmt="o", ms=4, capsize=3, label="ride (95 % interval)")
        ax.axhline(r["parameters"][p]["median"], color="k", lw=0.8, label="median")
        ax.set_title(f"{r['name']}" + (f" ({r['target']})" if r["target"] else "") + f": {p}", fontsize=8)
        ax.set_xticks(x)
        ax.set_xlabel("ride [index]")
        ax.set_ylabel(f"{p} [{_parameter_unit(r['name'], p)}]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    fig.suptitle(f"Fleet: spread of recurring effects over {sum(r['verdict'] != 'failed' for r in rides)} rides")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _parameter_unit(effect: str, name: str) -> str:
    """The unit the effect library gives a parameter."""
    from moto_vib_ros.model.effects import EFFECT_TYPES

    par = EFFECT_TYPES[effect].PARAMETERS.get(name) if effect in EFFECT_TYPES else None
    return par.unit if par is not None and par.unit else "-"
