"""Reference curves (experimental or standard data) read from CSV files with their provenance.

Two layouts are accepted; ``#`` lines are provenance/comments and are kept:

* long: columns ``quantity, freq_hz, magnitude[, phase_deg]`` with ``quantity`` one of ``sth``,
  ``am``, ``dpmi`` (points may sit at different frequencies per quantity);
* wide: ``freq_hz`` and any of ``sth_mag, sth_phase_deg, am_mag, am_phase_deg, dpmi_mag,
  dpmi_phase_deg`` (the layout ``moto-vib frf`` writes).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from moto_vib_ros.dsp.response import FrequencyResponse
from moto_vib_ros.errors import MotoVibError

QUANTITIES = ("sth", "am", "dpmi")


class ReferenceFileError(MotoVibError):
    """A reference CSV that cannot be read, naming the file, line and column."""


@dataclass
class Reference:
    """Curves from one file, with its provenance lines and a label for legends."""

    path: str
    label: str
    provenance: list[str] = field(default_factory=list)
    curves: dict[str, FrequencyResponse] = field(default_factory=dict)


def _float(path: str, line: int, col: str, text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise ReferenceFileError(f"{path}: line {line}, column '{col}': got {text!r}, expected a number") from None
    if not math.isfinite(x):
        raise ReferenceFileError(f"{path}: line {line}, column '{col}': got {text!r}, expected a finite number")
    return x


# Long: every check of a lab's reference file, each with its own one-line message.
def load_reference(path: str | Path, label: str | None = None) -> Reference:
    """Read a reference CSV (see module doc). Raises :class:`ReferenceFileError` on bad content."""
    p = Path(path)
    src = str(p)
    if p.exists() and not p.is_file():
        raise ReferenceFileError(f"{src}: not a regular file (a folder, pipe or device?); expected a reference CSV")
    try:
        lines = p.read_text().splitlines()
    except OSError as exc:
        raise ReferenceFileError(f"{src}: cannot read reference file ({exc.strerror})") from None
    provenance = [ln.lstrip("#").strip() for ln in lines if ln.startswith("#")]
    numbered = [(i + 1, ln) for i, ln in enumerate(lines) if ln.strip() and not ln.startswith("#")]
    if not numbered:
        raise ReferenceFileError(
            f"{src}: no header line; expected 'quantity,freq_hz,magnitude' or 'freq_hz,sth_mag,...'"
        )
    reader = csv.reader([ln for _, ln in numbered])
    header = [h.strip() for h in next(reader)]
    rows = list(reader)
    ref = Reference(src, label or p.stem, provenance)
    points: dict[str, list[tuple[float, float, float | None]]] = {}
    if "quantity" in header:
        for col in ("freq_hz", "magnitude"):
            if col not in header:
                raise ReferenceFileError(f"{src}: header {header}: column '{col}' is missing")
        iq, if_, im = header.index("quantity"), header.index("freq_hz"), header.index("magnitude")
        ip = header.index("phase_deg") if "phase_deg" in header else None
        for (lineno, _), row in zip(numbered[1:], rows, strict=True):
            q = row[iq].strip().lower()
            if q not in QUANTITIES:
                raise ReferenceFileError(
                    f"{src}: line {lineno}, column 'quantity': got {q!r}, expected one of {QUANTITIES}"
                )
            ph = _float(src, lineno, "phase_deg", row[ip]) if ip is not None and row[ip].strip() else None
            points.setdefault(q, []).append(
                (_float(src, lineno, "freq_hz", row[if_]), _float(src, lineno, "magnitude", row[im]), ph)
            )
    elif "freq_hz" in header:
        found = [q for q in QUANTITIES if f"{q}_mag" in header]
        if not found:
            raise ReferenceFileError(f"{src}: header {header}: expected at least one of sth_mag, am_mag, dpmi_mag")
        if_ = header.index("freq_hz")
        for (lineno, _), row in zip(numbered[1:], rows, strict=True):
            f = _float(src, lineno, "freq_hz", row[if_])
            for q in found:
                mag_txt = row[header.index(f"{q}_mag")].strip()
                if not mag_txt:
                    continue
                pcol = f"{q}_phase_deg"
                ph = _float(src, lineno, pcol, row[header.index(pcol)]) if pcol in header else None
                points.setdefault(q, []).append((f, _float(src, lineno, f"{q}_mag", mag_txt), ph))
    else:
        raise ReferenceFileError(f"{src}: header {header}: expected a 'quantity' or a 'freq_hz' column")
    for q, pts in points.items():
        pts.sort()
        f = np.array([x[0] for x in pts])
        if np.any(f <= 0):
            raise ReferenceFileError(f"{src}: quantity '{q}': frequencies must be > 0 Hz")
        phases = [x[2] for x in pts]
        mag = np.array([x[1] for x in pts], dtype=float)
        known = all(ph is not None for ph in phases)
        value = mag * np.exp(1j * np.radians(np.array(phases, dtype=float))) if known else mag.astype(complex)
        ref.curves[q] = FrequencyResponse(f, value, name=q, phase_known=known)
    return ref
