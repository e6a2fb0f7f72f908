"""Where an unexplained residual lives: its path, frequency band and kind, and the change of the model whose
first-order response it resembles most (for a verdict short of ``explained``: the cause may lie outside
the effect library, and this says where to look)."""

from __future__ import annotations

from typing import Any

import numpy as np

from moto_vib_ros.analysis.diagnose.classify import ResidualStats
from moto_vib_ros.analysis.diagnose.comparisons import Comparison
from moto_vib_ros.analysis.diagnose.context import Context
from moto_vib_ros.analysis.diagnose.dictionary import LINEAR_BASES, ElementResponses, StructuralResponses
from moto_vib_ros.analysis.diagnose.settings import PATHS

KIND = {"linear_coherent": "linear (coherent with the inputs)", "nonlinear": "nonlinear (a function of the motion)",
        "independent_excitation": "independent of the inputs (an excitation of its own)"}


def _patterns(elements: list[ElementResponses], structural: list[StructuralResponses], key: Comparison
              ) -> list[tuple[str, list[np.ndarray]]]:
    out = []
    for er in elements:
        if key in er.basis["v"]:
            out.append((f"stiffness/damping of {er.element}", [er.basis[b][key] for b in LINEAR_BASES]))
            out.append((f"a nonlinear law of {er.element}", [er.basis[b][key] for b in er.basis]))
    for sr in structural:
        first = next(iter(sr.basis.values()))
        if key not in first:
            continue
        label = (f"an element between {sr.target[0]} and {sr.target[1]}" if sr.kind == "pair"
                 else f"the mass of {sr.target}")
        out.append((label, [sr.basis[b][key] for b in sr.basis]))
    return out


def locate_residual(ctx: Context, stats: dict[str, ResidualStats], elements: list[ElementResponses],
                    structural: list[StructuralResponses], top: int = 3) -> list[dict[str, Any]]:
    """One entry per path whose residual is not noise: band, kind, and the ``top`` model changes whose
    first-order responses explain most of it (share of its band-passed power on the fit span)."""
    span = ctx.split.fit
    out = []
    for path, st in stats.items():
        if st.residual_class == "noise":
            continue
        key = PATHS[path]
        q = key.output
        if key not in ctx.pred:
            continue
        r = (ctx.scorer.bp(ctx.meas[q]) - ctx.scorer.bp(ctx.pred[key]))[span]
        power = float(np.sum(r**2))
        ranked = []
        for label, cols in _patterns(elements, structural, key):
            A = np.column_stack([c[span] for c in cols])
            coef, *_ = np.linalg.lstsq(A, r, rcond=None)
            ranked.append((1.0 - float(np.sum((r - A @ coef) ** 2)) / max(power, 1e-300), label))
        ranked.sort(reverse=True)
        out.append({"path": path, "kind": KIND.get(st.residual_class, st.residual_class),
                    "band_hz": st.excess_band_hz, "peak_hz": st.excess_peak_hz, "nrmse": round(st.nrmse, 4),
                    "resembles": [{"change": lab, "share": round(sh, 3)} for sh, lab in ranked[:top]]})
    return out
