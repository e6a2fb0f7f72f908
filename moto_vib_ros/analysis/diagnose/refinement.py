"""Least-squares refinement of one effect on the full integration, its correction for noisy inputs, and
its parameters' 95 % intervals.

The residual is the band-passed, per-comparison normalised difference of measurement and prediction on
a span of the training part (every 4th sample: the band ends at 20 Hz). Intervals come from a
cluster-robust ("sandwich") covariance over 3 s blocks of the ride,
``(J'J)^-1 (sum_b J_b' r~_b r~_b' J_b) (J'J)^-1``, with each block's residual ``r~_b = (I - H_bb)^-1 r_b`` as
if the block were left out of the fit (CR3, the linearised jackknife over ride segments: Bell & McCaffrey
2002). It needs one Jacobian (no refits), and unlike ``s^2 (J'J)^-1`` it does not assume the residual
white - the band-passed residual is correlated over ~1/0.5 Hz = 2 s, and any effect not yet in the model
is left in it. The plain sandwich (``r_b``) under-covers where a few blocks carry a parameter (a clock rate's
information sits in the fit span's end blocks: 77-85 % of intervals held the truth over 50 noise seeds; 92 %
with CR3). The quantile is Student's t with each parameter's Satterthwaite degrees of freedom
(:func:`block_dof`), at most blocks - 1.

The model is driven by *measured* inputs (the road profile, the seat IMU), whose sensor noise biases a
least-squares fit (errors in variables: a profilometer's 0.2 mm floor made a 30 kN/m element 1.7 % softer
in every one of ten seeds, outside its interval). Linear-stage effects are corrected by SIMEX (Cook &
Stefanski 1994): refitted with the inputs' own measured noise floor added once and twice more (four
replicates each), and the fit extrapolated quadratically to no input noise; the replicates' spread is
added to the interval. Element (nonlinear) laws are corrected the same way, but only once they are accepted
(each refit integrates the nonlinear model: 6x the cost of a candidate's fit and interval), so candidates are
judged on their uncorrected intervals. Effects fitted together are corrected together and get intervals
from one Jacobian over all their parameters (:func:`simex_correct_jointly`, :func:`joint_parameter_intervals`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize, stats

from moto_vib_ros.analysis.diagnose import fit_space
from moto_vib_ros.analysis.diagnose.comparisons import Comparison, Path
from moto_vib_ros.analysis.diagnose.context import Context
from moto_vib_ros.analysis.diagnose.kinds import kind_of
from moto_vib_ros.analysis.diagnose.residuals import Split, measured, predict
from moto_vib_ros.analysis.diagnose.sandwich import block_dof, left_out_score
from moto_vib_ros.analysis.diagnose.settings import (
    FIT_NFEV,
    FIT_SPAN_S,
    INTERVAL_BLOCK_S,
    LEVEL,
    NONLINEAR_FIT_NFEV,
    NONLINEAR_FIT_SPAN_S,
    SIMEX_ELEMENT_LAWS,
    SIMEX_REPLICATES,
    SIMEX_SCALES,
    SUB,
)
from moto_vib_ros.dynamics.statespace import rider_chain
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import Effect, Stage
from moto_vib_ros.model.realisation import InputTransform, element_ends, linear_part

BLOCK_S = INTERVAL_BLOCK_S


def effect_paths(ctx: Context, effect: Effect) -> tuple[Path, ...]:
    """The paths an effect changes: the rider path (driven by the measured seat) only when it acts on the
    rider's side of the seat; a model-wide or input effect changes both."""
    lin = linear_part(ctx.model)
    rider = set(rider_chain(lin))
    target = effect.target
    ends: tuple[str, ...]
    if getattr(effect, "element", None) is not None:
        ends = element_ends(lin, str(effect.element))  # type: ignore[attr-defined]
    elif getattr(effect, "between", None) is not None:
        ends = tuple(effect.between)  # type: ignore[attr-defined]
    elif getattr(effect, "node", None) is not None:
        ends = (str(target),)
    else:
        return (Path.ROAD, Path.RIDER)
    return (Path.ROAD, Path.RIDER) if any(x in rider for x in ends) else (Path.ROAD,)


def joint_paths(ctx: Context, effects: tuple[Effect, ...]) -> tuple[Path, ...]:
    """The paths any of ``effects`` changes."""
    return tuple(sorted({p for e in effects for p in effect_paths(ctx, e)}))


def stacked_fit_space(effects: tuple[Effect, ...], t_ref: float
                      ) -> tuple[np.ndarray, Callable[[np.ndarray], tuple[Effect, ...]], np.ndarray]:
    """``(z0, build, cuts)``: the effects' fit spaces (:func:`~.fit_space.to_fit_space`) stacked into one vector,
    ``z[cuts[i]:cuts[i + 1]]`` the i-th effect's."""
    spaces = [fit_space.to_fit_space(e, t_ref) for e in effects]
    cuts = np.cumsum([0] + [z.size for z, _ in spaces])

    def build(z: np.ndarray) -> tuple[Effect, ...]:
        return tuple(b(z[cuts[i]:cuts[i + 1]]) for i, (_, b) in enumerate(spaces))

    return np.concatenate([z for z, _ in spaces]), build, cuts


def fit_subspan(split: Split, fs: float, span_s: float) -> slice:
    """The first ``span_s`` seconds of the fit span (all of it when shorter)."""
    fit = split.fit
    return slice(fit.start, min(fit.stop, fit.start + int(span_s * fs)))


def fit_span_s(*effects: Effect) -> float:
    """Seconds of the fit span a fit of ``effects`` integrates: shorter when an element law is among them
    (each evaluation integrates it sample by sample)."""
    return NONLINEAR_FIT_SPAN_S if any(e.stage is Stage.ELEMENT for e in effects) else FIT_SPAN_S


def _solve(prob: SpanProblem, z0: np.ndarray, build: Callable[[np.ndarray], Any], max_nfev: int, xtol: float,
           ftol: float, jacobian_at_start: bool = False) -> np.ndarray:
    """Least squares of ``prob``'s residual over the fit-space vector ``z`` (every caller's one solver).

    ``jacobian_at_start``: the Jacobian is differenced once, at ``z0``, and kept (a chord method): for a
    problem whose solution lies close to ``z0`` (a SIMEX replicate, a few per cent of noise away from the
    clean fit) it converges to the same point to second order in the distance, and each iteration then
    costs one integration instead of one per parameter more."""
    scale = 1.0 / math.sqrt(prob.n)

    def fun(z: np.ndarray) -> np.ndarray:
        return prob.residual(build(z)) * scale

    if not jacobian_at_start:
        res = optimize.least_squares(fun, z0, method="trf", diff_step=1e-3, max_nfev=max_nfev, x_scale=1.0,
                                     xtol=xtol, ftol=ftol)
        return np.asarray(res.x, float)
    r0 = fun(z0)
    h = 1e-3 * np.where(z0 >= 0, 1.0, -1.0) * np.maximum(1.0, np.abs(z0))  # least_squares' own 2-point step
    J0 = np.empty((r0.size, z0.size))
    for j in range(z0.size):
        zj = z0.copy()
        zj[j] += h[j]
        J0[:, j] = (fun(zj) - r0) / (zj[j] - z0[j])

    def fun_from_start(z: np.ndarray) -> np.ndarray:
        return r0 if np.array_equal(z, z0) else fun(z)

    res = optimize.least_squares(fun_from_start, z0, jac=lambda _z: J0, method="trf", max_nfev=max_nfev,
                                 x_scale=1.0, xtol=xtol, ftol=ftol)
    return np.asarray(res.x, float)


@dataclass
class SpanProblem:
    """The weighted residual of ``ctx.model`` plus one effect on a span of the fit part."""

    ctx: Context
    span: slice
    paths: tuple[Path, ...]

    @classmethod
    def of(cls, ctx: Context, effect: Effect, span_s: float) -> SpanProblem:
        return cls(ctx, fit_subspan(ctx.split, ctx.data.fs, span_s), effect_paths(ctx, effect))

    @classmethod
    def of_several(cls, ctx: Context, effects: tuple[Effect, ...], span_s: float) -> SpanProblem:
        """The problem of several effects added together: every path any of them changes."""
        return cls(ctx, fit_subspan(ctx.split, ctx.data.fs, span_s), joint_paths(ctx, effects))

    def __post_init__(self) -> None:
        self.keys = [k for k in self.ctx.pred if k.path in self.paths]
        self._stop = self.span.stop
        self._meas_cache: dict[tuple, dict[Comparison, np.ndarray]] = {}

    def _meas_bp(self, model: Model) -> dict[Comparison, np.ndarray]:
        inputs = InputTransform(model)
        key = inputs.clock_key(self.ctx.data.topics)  # only the sensor effects move the measurement
        if key not in self._meas_cache:
            meas = measured(model, self.ctx.data, self._stop)
            self._meas_cache[key] = {k: self.ctx.scorer.bp(meas[k.output])[self.span] for k in self.keys}
        return self._meas_cache[key]

    @property
    def n(self) -> int:
        return len(self.keys) * len(range(0, self.span.stop - self.span.start, SUB))

    def residual(self, effect: Effect | tuple[Effect, ...]) -> np.ndarray:
        """Per comparison ``(measured - predicted) / rms(measured)``, band-passed, every SUB-th sample, of the
        context's model with ``effect`` (or several) added."""
        model = self.ctx.model.with_effects(*(effect if isinstance(effect, tuple) else (effect,)))
        m_bp = self._meas_bp(model)
        try:
            pred = predict(model, self.ctx.data, self._stop, self.paths)
        except (ValueError, np.linalg.LinAlgError):
            return np.full(self.n, 1e3)
        parts = []
        for k in self.keys:
            m = m_bp[k]
            parts.append(((m - self.ctx.scorer.bp(pred[k])[self.span]) / math.sqrt(np.mean(m**2)))[::SUB])
        r = np.concatenate(parts)
        return np.nan_to_num(r, nan=1e3, posinf=1e3, neginf=-1e3)

    def blocks(self) -> np.ndarray:
        """The ride block of every residual entry (BLOCK_S seconds of stamp time)."""
        idx = np.arange(0, self.span.stop - self.span.start, SUB)
        b = (idx / self.ctx.data.fs // BLOCK_S).astype(int)
        return np.tile(b, len(self.keys))


def refine_effect(ctx: Context, effect: Effect, span_s: float, max_nfev: int = NONLINEAR_FIT_NFEV) -> Effect:
    """Least squares of the effect's fitted parameters (in its fit space) on the first ``span_s`` of the fit
    span."""
    prob = SpanProblem.of(ctx, effect, span_s)
    z0, build = fit_space.to_fit_space(effect, ctx.data.t[prob.span.start])
    return build(_solve(prob, z0, build, max_nfev, xtol=1e-4, ftol=1e-5))


def refine_jointly(ctx: Context, effects: tuple[Effect, ...], span_s: float, max_nfev: int = FIT_NFEV
                   ) -> tuple[Effect, ...]:
    """Least squares of several effects' fitted parameters at once, added to ``ctx.model`` in this order."""
    prob = SpanProblem.of_several(ctx, effects, span_s)
    z0, build, _ = stacked_fit_space(effects, ctx.data.t[prob.span.start])

    return build(_solve(prob, z0, build, max_nfev, xtol=1e-5, ftol=1e-6))


@dataclass
class Intervals:
    """95 % intervals of an effect's fitted parameters, and the covariance they come from."""

    names: tuple[str, ...]
    value: np.ndarray
    low: np.ndarray
    high: np.ndarray
    cov: np.ndarray  # of the physical parameters (delta method)
    block_gram: np.ndarray  # (blocks, p, p): each block's weights' Gram, for a contrast's degrees of freedom
    derived: dict[str, list[float]] = field(default_factory=dict)  # of parameters derived from fitted ones

    def as_dict(self) -> dict[str, list[float]]:
        out = {k: [_round(lo), _round(hi)] for k, lo, hi in zip(self.names, self.low, self.high, strict=True)}
        return {**out, **self.derived}

    def sd(self) -> np.ndarray:
        """Each parameter's standard error as its interval states it: the half-width over its own t quantile."""
        q = stats.t.ppf(0.5 + LEVEL / 2, block_dof(self.block_gram, np.eye(len(self.names))))
        return (self.high - self.low) / (2 * q)

    def contains(self, name: str, x: float) -> bool:
        i = self.names.index(name)
        return bool(self.low[i] <= x <= self.high[i])

    def contrast_contains(self, a: dict[str, float], x: float) -> bool:
        """Whether the interval of ``sum a_i p_i`` contains ``x``."""
        v = np.array([a.get(k, 0.0) for k in self.names])
        est = float(v @ self.value)
        dof = block_dof(self.block_gram, v[:, None])[0]
        half = stats.t.ppf(0.5 + LEVEL / 2, dof) * math.sqrt(max(float(v @ self.cov @ v), 0.0))
        return est - half <= x <= est + half


def _round(x: float) -> float:
    return float(f"{x:.6g}")


def parameter_intervals(ctx: Context, effect: Effect, span_s: float, extra_cov_z: np.ndarray | None = None
                        ) -> Intervals:
    """Cluster-robust 95 % intervals of ``effect``'s fitted parameters at their values (see module), with
    ``ctx.model`` held fixed; ``extra_cov_z`` (e.g. the SIMEX correction's) is added in the effect's fit
    space (its scaling moves by the correction, a few per cent: neglected)."""
    return joint_parameter_intervals(ctx, (effect,), span_s, extra_cov_z)[0]


# Long: the Jacobian, the block-diagonal map to physical units and the sandwich are one computation.
def joint_parameter_intervals(ctx: Context, effects: tuple[Effect, ...], span_s: float,
                              extra_cov_z: np.ndarray | None = None) -> list[Intervals]:
    """Intervals of several effects added to ``ctx.model`` together: one Jacobian over all their fitted
    parameters and one sandwich covariance, so each interval is marginal over the others' uncertainty
    (a wheelbase delay that trades against a clock offset widens both), not conditional on their values."""
    prob = SpanProblem.of_several(ctx, effects, span_s)
    t_ref = float(ctx.data.t[prob.span.start])
    z0, build, cuts = stacked_fit_space(effects, t_ref)

    r0 = prob.residual(build(z0))
    h = 1e-3 * np.maximum(np.abs(z0), 1.0)
    J = np.empty((r0.size, z0.size))
    X = np.zeros((z0.size, z0.size))  # d(physical) / dz, block diagonal
    for j in range(z0.size):
        zp, zm = z0.copy(), z0.copy()
        zp[j] += h[j]
        zm[j] -= h[j]
        ep, em = build(zp), build(zm)
        J[:, j] = (prob.residual(ep) - prob.residual(em)) / (2 * h[j])
        i = int(np.searchsorted(cuts, j, side="right")) - 1
        X[cuts[i]:cuts[i + 1], j] = (fit_space.vector(ep[i]) - fit_space.vector(em[i])) / (2 * h[j])
    for i, eff in enumerate(effects):  # a wrapped phase's derivatives are analytic, not differenced
        names = fit_space.fitted_parameters(eff)
        for k, name in enumerate(names):
            if eff.PARAMETERS[name].circular:
                row = cuts[i] + k
                X[row] = 0.0
                X[row, row] = 1.0
                if "freq_hz" in names:
                    jf = cuts[i] + names.index("freq_hz")
                    X[row, jf] = kind_of(eff).phase_per_freq(eff, t_ref) * X[jf, jf]  # type: ignore[misc]
    blocks = prob.blocks()
    g = int(blocks.max()) + 1
    A = J.T @ J
    bread = np.linalg.pinv(A)
    XB = X @ bread  # each block's score weighs on the physical values through this
    scores, gram = np.empty((g, z0.size)), np.empty((g, z0.size, z0.size))
    for b in range(g):
        J_b, r_b = J[blocks == b], r0[blocks == b]
        A_b = J_b.T @ J_b
        scores[b] = left_out_score(A, bread, A_b, J_b.T @ r_b)
        gram[b] = XB @ A_b @ XB.T  # the Gram of the block's sample weights on the physical values
    # not centred: at a noise-corrected point the scores' shared mean adds about d d' / blocks to the covariance
    # (d the correction), an allowance for the extrapolation's error that grows with the correction (centred,
    # untuned batch 2's neck came out k x 1.014 [1.002, 1.025] beside its damping, true k x 1)
    meat = scores.T @ scores
    cov_z = bread @ meat @ bread
    if extra_cov_z is not None:  # of the stacked fit space (e.g. a SIMEX correction's)
        cov_z = cov_z + extra_cov_z
    qs = stats.t.ppf(0.5 + LEVEL / 2, block_dof(gram, np.eye(z0.size)))
    sd_z = np.sqrt(np.maximum(np.diag(cov_z), 0.0))
    x0 = np.concatenate([fit_space.vector(e) for e in build(z0)])
    low, high = np.empty(z0.size), np.empty(z0.size)
    for j in range(z0.size):
        q = qs[j]
        i = int(np.searchsorted(cuts, j, side="right")) - 1
        own = np.abs(X[j]) > 1e-12 * max(np.abs(X[j]).max(), 1e-300)
        circular = effects[i].PARAMETERS[fit_space.fitted_parameters(effects[i])[j - cuts[i]]].circular
        if own.sum() == 1 and own[j]:  # a coordinate of its own (log or scaled): map the z interval
            zp, zm = z0.copy(), z0.copy()
            zp[j] += q * sd_z[j]
            zm[j] -= q * sd_z[j]
            a, b = (float(fit_space.vector(build(z)[i])[j - cuts[i]]) for z in (zm, zp))
            low[j], high[j] = min(a, b), max(a, b)
        else:  # e.g. a phase referred to stamp 0 of a fitted frequency: delta method
            sd = math.sqrt(max(float(X[j] @ cov_z @ X[j]), 0.0))
            low[j], high[j] = x0[j] - q * sd, x0[j] + q * sd
            if circular and q * sd >= math.pi:
                low[j], high[j] = x0[j] - math.pi, x0[j] + math.pi  # undetermined: any phase
    cov_x = X @ cov_z @ X.T
    return [Intervals(fit_space.fitted_parameters(e), x0[a:b], low[a:b], high[a:b], cov_x[a:b, a:b],
                      gram[:, a:b, a:b]) for e, a, b in zip(effects, cuts[:-1], cuts[1:], strict=True)]


def simex_correct(ctx: Context, effect: Effect, span_s: float, element_laws: bool | None = None
                  ) -> tuple[Effect, np.ndarray | None]:
    """``(corrected effect, covariance of the correction in fit space)`` for input-noise bias (see module);
    the effect unchanged and None for a stage not corrected or inputs without a measurable floor.
    ``element_laws``: correct an element law too (default :data:`SIMEX_ELEMENT_LAWS`)."""
    corrected, cov = simex_correct_jointly(ctx, (effect,), span_s, element_laws)
    return corrected[0], cov


def simex_correct_jointly(ctx: Context, effects: tuple[Effect, ...], span_s: float,
                          element_laws: bool | None = None) -> tuple[tuple[Effect, ...], np.ndarray | None]:
    """SIMEX of several effects fitted together: every replicate refits all of them, so an input-stage
    parameter that traded against a noise-biased linear one (a wheelbase delay against a mass's attenuated
    gain) is corrected with it. Applied when a linear-stage effect is among them and no element law (each
    refit would integrate it; ``element_laws``, default SIMEX_ELEMENT_LAWS, corrects those too); ``(effects,
    None)`` otherwise. The covariance is of the stacked fit space."""
    laws = any(e.stage is Stage.ELEMENT for e in effects)
    if element_laws is None:
        element_laws = SIMEX_ELEMENT_LAWS
    # a sensor's gain or filter scales what it reads, fitted through the noisy drives like a linear change
    scales = any(e.stage is Stage.LINEAR or e.stream_gain(str(e.target)) != 1.0
                 or e.stream_filter(str(e.target)) is not None for e in effects)
    if (laws and not element_laws) or not (laws or scales):
        return effects, None
    paths = joint_paths(ctx, effects)
    topics = [tp for p in (Path.ROAD, Path.RIDER) if p in paths for tp in p.drivers]  # the noise draws' order
    topics = [tp for tp in topics if ctx.data.has(tp) and ctx.data.noise_density(tp)]
    if not topics:
        return effects, None
    span = fit_subspan(ctx.split, ctx.data.fs, span_s)
    z0, build, _ = stacked_fit_space(effects, float(ctx.data.t[span.start]))

    rng = np.random.default_rng(20261217)  # fixed: a diagnosis is reproducible
    means, sims = [], []
    for scale in SIMEX_SCALES:
        zs = []
        for _ in range(SIMEX_REPLICATES):
            noisy = ctx.data.with_added_noise(topics, scale, rng)
            nctx = Context(ctx.model, noisy, ctx.split, ctx.scorer, ctx.meas, ctx.pred)  # type: ignore[arg-type]
            zs.append(_solve(SpanProblem(nctx, span, paths), z0, build, FIT_NFEV * len(effects), xtol=1e-5, ftol=1e-6,
                              jacobian_at_start=True))
        zs_a = np.array(zs)
        means.append(zs_a.mean(axis=0))
        sims.append(np.cov(zs_a.T, ddof=1).reshape(z0.size, z0.size) / SIMEX_REPLICATES)
    # quadratic through lambda = 0, 1, 2, evaluated at -1
    z_corr = 3 * z0 - 3 * means[0] + means[1]
    return build(z_corr), 9 * sims[0] + sims[1]
