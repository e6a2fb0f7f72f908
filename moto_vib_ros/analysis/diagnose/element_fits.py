"""Element effects (asymmetric damping, progressive stiffness, Coulomb friction): screened by first-order
fits of the element dictionary (the best are refined by :func:`.refinement.refine_effect`)."""

from __future__ import annotations

import math

import numpy as np

from moto_vib_ros.analysis.diagnose.dictionary import ElementResponses
from moto_vib_ros.analysis.diagnose.fitters import Context
from moto_vib_ros.analysis.diagnose.residuals import span_len
from moto_vib_ros.model.effects import AsymmetricDamping, CoulombFriction, Effect, ProgressiveStiffness
from moto_vib_ros.model.realisation import linear_part


def screen_element_effects(ctx: Context, dictionaries: list[ElementResponses]) -> list[tuple[float, Effect]]:
    """First-order fits of every element effect: (predicted fit cost, effect), best first.

    The cost is the current model's cost over all comparisons on the fit span, less the reduction the
    first-order fit achieves on the comparisons of the element's path (comparable with other fits).
    """
    span = ctx.split.fit
    total = ctx.fit_cost
    out = []
    for er in dictionaries:
        keys = list(er.basis["v"])
        m_bp = {k: ctx.scorer.bp(ctx.meas[k.split(".")[1]])[span] for k in keys}
        r_bp = {k: m_bp[k] - ctx.scorer.bp(ctx.pred[k])[span] for k in keys}
        w = {k: 1.0 / math.sqrt(np.mean(m_bp[k] ** 2)) for k in keys}
        b = np.concatenate([r_bp[k] * w[k] for k in keys])
        path_cost = float(np.sum(b**2) / span_len(span))

        def lsq(bases: list[str], er: ElementResponses = er, keys: list[str] = keys, b: np.ndarray = b,
                w: dict[str, float] = w, path_cost: float = path_cost) -> tuple[np.ndarray, float]:
            # the basis is the response to +phi of the element's tension input (realisation-signed)
            A = np.column_stack([np.concatenate([er.basis[bn][k][span] * w[k] for k in keys]) for bn in bases])
            coef, *_ = np.linalg.lstsq(A, b, rcond=None)
            return coef, total - path_cost + float(np.sum((b - A @ coef) ** 2) / span_len(span))

        el = linear_part(ctx.model).element(er.element)
        coef, c = lsq(["v", "vpos"])
        cc, cr = el.damping + coef[0], el.damping + coef[0] + coef[1]
        if cc >= 0 and cr >= 0:
            out.append((c, AsymmetricDamping(er.element, float(cc), float(cr))))
        coef, c = lsq(["e3"])
        if coef[0] > 0 and el.stiffness > 0:
            out.append((c, ProgressiveStiffness(er.element, float(math.sqrt(el.stiffness / coef[0])))))
        coef, c = lsq(["sign"])
        if coef[0] > 0:
            out.append((c, CoulombFriction(er.element, float(coef[0]))))
    out.sort(key=lambda x: x[0])
    return out
