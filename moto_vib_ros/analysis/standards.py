"""Reference curves from standards, computed from the standard's own definition.

ISO 5982:2001 (*Mechanical vibration and shock - Range of idealized values to characterize seated-body
biodynamic response under vertical vibration*), Annex C: the mean seat-to-head transmissibility of
seated adults (49-93 kg, no backrest, 0.5-20 Hz) as the rational function
``H(s) = K P(s) / Q(s)`` with ``s = j f`` (f in Hz, not rad/s), ``K = 275``,
``P(s) = prod (s^2 + A_i s + B_i)`` for ``A = (13.16, 4.24, 3.62)``, ``B = (149.65, 38.0, 9.83)`` and
``Q(s) = prod (s^2 + C_i s + D_i)`` for ``C = (28.21, 10.69, 3.67, 3.78)``, ``D = (324.0, 121.0, 30.25,
12.96)``. The standard's check values of ``|H|`` (:data:`ISO5982_STH_CHECK`) are reproduced to their
three decimals (test).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from moto_vib_ros.dsp.response import FrequencyResponse

ISO5982_K = 275.0
ISO5982_A = (13.16, 4.24, 3.62)
ISO5982_B = (149.65, 38.0, 9.83)
ISO5982_C = (28.21, 10.69, 3.67, 3.78)
ISO5982_D = (324.0, 121.0, 30.25, 12.96)
ISO5982_STH_CHECK = ((0.5, 1.002), (2.0, 1.074), (4.0, 1.472), (4.5, 1.502), (5.0, 1.465), (10.0, 0.962),
                     (20.0, 0.495))
ISO5982_BAND_HZ = (0.5, 20.0)
ISO5982_FILE = "iso5982_2001_annex_c_sth.csv"
ISO5982_PROVENANCE = (
    "ISO 5982:2001 Annex C: mean seat-to-head transmissibility of seated adults (49-93 kg, no backrest),",
    "0.5-20 Hz; H(s) = K P(s)/Q(s), s = j f (f in Hz), K = 275, P = prod(s^2 + A s + B), Q = prod(s^2 + C s + D),",
    "A = (13.16, 4.24, 3.62), B = (149.65, 38.0, 9.83), C = (28.21, 10.69, 3.67, 3.78), D = (324.0, 121.0, 30.25, "
    "12.96).",
    "Sampled from that definition by moto_vib_ros.analysis.standards.write_iso5982_reference (40 log-spaced points).",
)


def iso5982_sth(freq_hz: np.ndarray | list[float]) -> FrequencyResponse:
    """ISO 5982:2001 Annex C seat-to-head transmissibility at ``freq_hz`` [Hz] (defined for 0.5-20 Hz)."""
    f = np.asarray(freq_hz, dtype=float)
    s = 1j * f  # the standard's variable: j times the frequency in Hz
    p = np.prod([s**2 + a * s + b for a, b in zip(ISO5982_A, ISO5982_B, strict=True)], axis=0)
    q = np.prod([s**2 + c * s + d for c, d in zip(ISO5982_C, ISO5982_D, strict=True)], axis=0)
    return FrequencyResponse(f, ISO5982_K * p / q, "-", "sth")


def write_iso5982_reference(path: str | Path, n: int = 40) -> Path:
    """The shipped reference CSV (long layout, provenance in ``#`` lines) sampled from the definition."""
    f = np.geomspace(*ISO5982_BAND_HZ, n)
    h = iso5982_sth(f)
    lines = [f"# {line}" for line in ISO5982_PROVENANCE] + ["quantity,freq_hz,magnitude,phase_deg"]
    lines += [f"sth,{fi:.6g},{m:.6f},{ph:.4f}" for fi, m, ph in zip(f, h.magnitude, h.phase_deg, strict=True)]
    p = Path(path)
    p.write_text("\n".join(lines) + "\n")
    return p
