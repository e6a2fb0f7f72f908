"""Element effects (asymmetric damping, progressive stiffness, Coulomb friction): screened by first-order
fits of the element dictionary, the best refined by nonlinear least squares on the full integration."""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize

from moto_vib_ros.analysis.diagnose.dictionary import ElementResponses, path_elements
from moto_vib_ros.analysis.diagnose.fitters import Context
from moto_vib_ros.analysis.diagnose.residuals import predict, span_len
from moto_vib_ros.analysis.diagnose.settings import NONLINEAR_FIT_SPAN_S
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


def refine_element_effect(ctx: Context, effect: Effect, span_s: float = NONLINEAR_FIT_SPAN_S, max_nfev: int = 8,
                          with_cost: bool = True) -> tuple[Effect, float]:
    """Nonlinear least squares of the effect's parameters on the full integration.

    Fitted on the first ``span_s`` seconds of the fit span; returns the effect and the cost over all
    comparisons on that span (comparable between candidates refined on the same span; NaN without
    ``with_cost``, which saves one integration of the span).
    """
    d = ctx.data
    span = slice(ctx.split.fit.start, min(ctx.split.fit.stop, ctx.split.fit.start + int(span_s * d.fs)))
    stop = span.stop
    # a motorcycle element leaves the rider-path predictions (driven by the measured seat) unchanged
    paths = ("road", "rider") if effect.target in path_elements(ctx.model, "imu_seat") else ("road",)
    keys = [k for k in ctx.pred if k.split(".")[0] in paths]
    m_bp = {k: ctx.scorer.bp(ctx.meas[k.split(".")[1]][:stop])[span] for k in keys}
    w = {k: 1.0 / math.sqrt(np.mean(m_bp[k] ** 2)) for k in keys}
    sub = 4  # every 4th sample: the band ends at 20 Hz, well below the 100 Hz this leaves

    z0, build = effect.to_fit_space()  # scaled, log where the effect declares it

    def residuals(z: np.ndarray) -> np.ndarray:
        model = ctx.model.with_effects(build(z))
        try:
            pred = predict(model, d, stop, paths)
        except (ValueError, np.linalg.LinAlgError):
            return np.full(sum(m_bp[k][::sub].size for k in keys), 1e3)
        parts = [(m_bp[k] - ctx.scorer.bp(pred[k])[span]) * w[k] for k in keys]
        r = np.concatenate([p[::sub] for p in parts])
        return np.nan_to_num(r, nan=1e3, posinf=1e3, neginf=-1e3) / math.sqrt(r.size)

    res = optimize.least_squares(residuals, z0, method="trf", diff_step=1e-3, max_nfev=max_nfev,
                                 x_scale=1.0, xtol=1e-4, ftol=1e-5)
    eff = build(res.x)
    if not with_cost:
        return eff, math.nan
    try:
        cost = ctx.scorer.cost(ctx.meas, predict(ctx.model.with_effects(eff), d, stop), span)
    except (ValueError, np.linalg.LinAlgError):
        cost = math.inf
    return eff, cost


