"""Figures in the style of the paper's Figures 2-4: magnitude (left) and phase (right) vs frequency."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display on the machines this runs on
import matplotlib.pyplot as plt

from moto_vib_ros.analysis.reference import Reference
from moto_vib_ros.dynamics.frequency import FrequencyResponse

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
    for i, ref in enumerate(references):
        c = ref.curves.get(quantity)
        if c is None:
            continue
        ax_m.plot(c.freq_hz, c.magnitude, markers[i % len(markers)], mfc="none", label=ref.label)
        if c.phase_deg is not None:
            ax_p.plot(c.freq_hz, c.phase_deg, markers[i % len(markers)], mfc="none", label=ref.label)
    for ax in (ax_m, ax_p):
        ax.set_xlabel("Frequency [Hz]")
        ax.grid(True, alpha=0.3)
        ax.set_xlim(left=0)
    ax_m.set_ylabel(ylabel)
    ax_p.set_ylabel("Phase [deg]")
    ax_m.legend(fontsize=8)
    fig.suptitle(title + title_suffix)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return fig
