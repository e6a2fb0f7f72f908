"""Judging a candidate: resolution, 95 % intervals with the input-noise correction, significance on the
held-out part, equally good explanations, and the joint refit that removes effects which only trade off
(:class:`Judging`, the half of :class:`~.selection.Diagnosis` that decides what is reported)."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
from scipy import linalg

from moto_vib_ros.analysis.diagnose.classify import noise_only_residual_psd
from moto_vib_ros.analysis.diagnose.comparisons import Comparison
from moto_vib_ros.analysis.diagnose.fitters import Context
from moto_vib_ros.analysis.diagnose.refinement import (
    BLOCK_S,
    Intervals,
    fit_span_s,
    joint_parameter_intervals,
    parameter_intervals,
    refine_effect,
    refine_jointly,
    simex_correct,
    simex_correct_jointly,
)
from moto_vib_ros.analysis.diagnose.residuals import RideData, Scorer, Split, head, span_len
from moto_vib_ros.analysis.diagnose.result import Round, effect_parameters
from moto_vib_ros.analysis.diagnose.settings import (
    AT_BOUND,
    BAND_HZ,
    MIN_GAIN,
    SIGNIFICANCE_T,
    TIE,
    WORSE_T,
)
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import Effect, Stage


class Judging:
    """What decides whether a fitted effect is reported (mixed into :class:`~.selection.Diagnosis`)."""

    data: RideData
    split: Split
    scorer: Scorer
    base_model: Model
    sample_period_s: dict[str, float]
    rejected: list[dict[str, Any]]
    _noise_cost: dict[str, float]

    def progress(self, msg: str) -> None:  # replaced per instance by the caller's callback
        pass

    def context(self, model: Model) -> Context:
        raise NotImplementedError

    def errors(self, ctx: Context) -> dict[str, Any]:
        raise NotImplementedError

    def holdout_cost(self, ctx: Context) -> float:
        return self.scorer.cost(ctx.meas, ctx.pred, self.split.hold)

    def holdout_block_costs(self, ctx: Context) -> np.ndarray:
        """The held-out cost per BLOCK_S block (their mean is :meth:`holdout_cost`): for paired comparisons."""
        per = self.holdout_block_costs_by_comparison(ctx)
        return np.sum(list(per.values()), axis=0) if per else np.zeros(1)

    def holdout_block_costs_by_comparison(self, ctx: Context) -> dict[Comparison, np.ndarray]:
        """Each comparison's held-out cost per BLOCK_S block (whole blocks only)."""
        hold = self.split.hold
        blk = (np.arange(span_len(hold)) / self.data.fs // BLOCK_S).astype(int)
        n = max(int(span_len(hold) / self.data.fs // BLOCK_S), 1)
        inside = blk < n
        blk = np.where(inside, blk, 0)
        out = {}
        for key, p in ctx.pred.items():
            m = self.scorer.bp(head(ctx.meas[key.output], p.size))[hold]
            r2 = (m - self.scorer.bp(p)[hold]) ** 2 / max(float(np.mean(m**2)), 1e-30)
            out[key] = np.bincount(blk, r2 * inside, n) / np.bincount(blk, inside, n)
        return out

    def made_worse(self, before: Context, after: Context) -> list[str]:
        """The comparisons ``after`` leaves worse on the held-out part than ``before`` by more than their noise
        band: the mean paired block difference above WORSE_T standard errors and above TIE of the cost."""
        b0 = self.holdout_block_costs_by_comparison(before)
        b1 = self.holdout_block_costs_by_comparison(after)
        worse = []
        for key in b0.keys() & b1.keys():
            d = b1[key] - b0[key]
            se = float(np.std(d, ddof=1) / math.sqrt(d.size)) if d.size > 1 else 0.0
            if float(np.mean(d)) > max(WORSE_T * se, TIE * float(np.mean(b0[key]))):
                worse.append(key)
        return sorted(str(k) for k in worse)

    def improves(self, before: Context, after: Context) -> bool:
        """Whether ``after`` is a real improvement on the held-out part: the comparisons it changes lose at
        least MIN_GAIN of their cost (an effect on one path is not diluted by the others' noise), and the
        held-out blocks improve significantly (paired t >= SIGNIFICANCE_T)."""
        hold = self.split.hold
        c0 = {k: v**2 for k, v in self.scorer.nrmse(before.meas, before.pred, hold).items()}
        c1 = {k: v**2 for k, v in self.scorer.nrmse(after.meas, after.pred, hold).items()}
        changed = [k for k in c0 if abs(c1[k] - c0[k]) > 1e-3 * c0[k]]
        if not changed:
            return False
        # of the cost above what sensor noise alone leaves: an effect must explain a share of what can be
        # explained (a noise-dominated comparison does not dilute it, a large foreign residual does not hide
        # a proxy's tiny gain)
        above = sum(max(c0[k] - self.noise_cost(before, k), 0.05 * c0[k]) for k in changed)
        gain = (sum(c0[k] for k in changed) - sum(c1[k] for k in changed)) / above
        d = self.holdout_block_costs(before) - self.holdout_block_costs(after)
        t = float(np.mean(d) / (np.std(d, ddof=1) / math.sqrt(d.size))) if d.size > 1 and np.std(d) > 0 else 0.0
        return gain >= MIN_GAIN and t >= SIGNIFICANCE_T

    def noise_cost(self, ctx: Context, key: Comparison) -> float:
        """The held-out cost sensor noise alone would leave on comparison ``key`` (0 when no floor is read):
        the noise-only residual PSD (:func:`noise_only_residual_psd`) over the band, over the measured power."""
        if key not in self._noise_cost:
            out = key.output
            psd = noise_only_residual_psd(ctx.model, self.data, key.path, out)
            cost = 0.0
            if psd is not None:
                f = np.linspace(BAND_HZ[0], BAND_HZ[1], 400)
                m = self.scorer.bp(ctx.meas[out])[self.split.hold]
                cost = float(np.trapezoid(psd(f), f) / max(np.mean(m**2), 1e-300))
            self._noise_cost[key] = cost
        return self._noise_cost[key]

    def noise_power(self, ctx: Context) -> dict[Comparison, float]:
        """Per comparison the band-passed residual power sensor noise alone leaves (:meth:`noise_cost` times the
        held-out measured power)."""
        hold = self.split.hold
        return {k: self.noise_cost(ctx, k) * float(np.mean(self.scorer.bp(ctx.meas[k.output])[hold] ** 2))
                for k in ctx.pred}

    @staticmethod
    def equally_good(a: np.ndarray, best: np.ndarray) -> bool:
        """Whether ``a``'s held-out block costs are as good as the best's: within the noise (paired t below 2)
        or within TIE of it (a difference no one would act on, however consistent)."""
        d = a - best
        se = float(np.std(d, ddof=1) / math.sqrt(d.size)) if d.size > 1 else 0.0
        return bool(np.mean(d) <= max(2.0 * se, TIE * float(np.mean(best))))


    def significant(self, ctx: Context, effect: Effect) -> tuple[Effect, Intervals] | None:
        """The effect as far as the data resolve it, with its 95 % intervals; None when they do not.

        Not resolved: below the streams' resolution (:meth:`Effect.below_resolution`), outside what the band
        tells apart (:meth:`Effect.outside_band`: a body whose mount resonates above it), a parameter's
        interval containing its null value, or a null contrast's (equal compression and rebound). An
        effect with optional parts keeps those that are resolved, refitted without the others.
        """
        if effect.below_resolution(self.sample_period_s):
            return self._reject(effect, "below the resolution of the streams (a tenth of a sample period)")
        if (why := effect.outside_band(BAND_HZ)) is not None:
            return self._reject(effect, f"not resolved in the band: {why}")
        span_s = fit_span_s(effect)
        self.progress(f"intervals {effect.label}")
        effect, iv = self.corrected_with_intervals(ctx, effect, span_s)
        nulls = [k for k in iv.names if effect.PARAMETERS[k].null is not None
                 and iv.contains(k, float(effect.PARAMETERS[k].null))]  # type: ignore[arg-type]
        if effect.OPTIONAL_PARTS and nulls:
            keep = [k for k in iv.names if k not in nulls]
            if not keep:
                return self._reject(effect, f"every interval contains its null ({', '.join(nulls)})", iv)
            effect = refine_effect(ctx, effect.reduced(keep), span_s, max_nfev=12)
            effect, iv = self.corrected_with_intervals(ctx, effect, span_s)
        why = self._unresolved(effect, iv)
        if why:
            return self._reject(effect, why, iv)
        return effect, iv

    @staticmethod
    def corrected_with_intervals(ctx: Context, effect: Effect, span_s: float, element_laws: bool | None = None
                                 ) -> tuple[Effect, Intervals]:
        """The fit corrected for input noise (SIMEX: linear-stage effects; element laws with ``element_laws``)
        and its 95 % intervals (derived parameters, e.g. a wheelbase from a delay and the speed, get theirs
        from the fitted ones)."""
        fitted = effect.fitted_form()
        corrected, extra = simex_correct(ctx, fitted, span_s, element_laws)
        if not Judging._in_bounds(corrected):
            corrected, extra = fitted, None  # an extrapolation outside the bounds is no correction
        iv = parameter_intervals(ctx, corrected, span_s, extra)
        out = effect.with_fitted(corrected, ctx.data.speed)
        iv.derived = out.derived_intervals(iv.as_dict(), ctx.data.speed)
        return out, iv

    def refit_around_laws(self, base: Model, effects: tuple[Effect, ...]) -> tuple[Effect, ...]:
        """``effects`` with the non-element ones refitted together (one least squares) and the element laws held
        in the model as they are: a delay or clock that took up a law's share gives it back, at the cost of
        integrating the law in every evaluation (a joint Jacobian through a piecewise law would be rough)."""
        laws = tuple(e for e in effects if e.stage is Stage.ELEMENT)
        free = [i for i, e in enumerate(effects) if e.stage is not Stage.ELEMENT]
        if not free:
            return effects
        ctx = self.context(replace(base, effects=base.effects + laws))
        fitted = refine_jointly(ctx, tuple(effects[i].fitted_form() for i in free), fit_span_s(*effects))
        out = list(effects)
        for i, f in zip(free, fitted, strict=True):
            out[i] = effects[i].with_fitted(f, self.data.speed)
        return tuple(out)

    def joint_refit(self, model: Model, rounds: list[Round], alone_again: bool = False) -> Model:
        """The added effects refitted all at once (one least squares over every fitted parameter), so no
        parameter keeps the compromise it made before a later effect explained its share; then each must
        still improve the held-out part over the model without it (:meth:`improves`), or it is removed as
        one that only traded off against the others. Intervals anew, marginal over every added effect's parameters
        (:func:`~.refinement.joint_parameter_intervals`); an effect whose joint interval holds its null is removed.
        ``alone_again``: one effect is left of several (the others dropped), fitted and judged with them: it is
        refitted and judged alone the same way."""
        n0 = len(self.base_model.effects)
        if len(model.effects) - n0 < (1 if alone_again else 2):
            return model
        base = replace(model, effects=model.effects[:n0])
        added = model.effects[n0:]
        nonlinear = any(e.stage is Stage.ELEMENT for e in added)
        span_s = fit_span_s(*added)
        self.progress("joint refit")
        if nonlinear:
            # a piecewise element law makes the joint finite-difference Jacobian rough: one effect at a time,
            # each with all the others in the model (one sweep in the order added)
            for i, eff in enumerate(added):
                others = self.context(replace(model, effects=model.effects[:n0] + added[:i] + added[i + 1:]))
                new = eff.with_fitted(refine_effect(others, eff.fitted_form(), fit_span_s(eff), max_nfev=12),
                                      self.data.speed)
                added = (*added[:i], new, *added[i + 1:])
        else:
            fitted = refine_jointly(self.context(base), tuple(e.fitted_form() for e in added), span_s)
            added = tuple(e.with_fitted(f, self.data.speed) for e, f in zip(added, fitted, strict=True))
        full = self.context(replace(model, effects=model.effects[:n0] + added))
        for eff in added:
            self.progress(f"still needed? {eff.name}")
            rest = tuple(e for e in added if e is not eff)
            if not nonlinear and len(rest) > 1:  # the others refitted without it: a trade-off shows
                rest = tuple(e.with_fitted(f, self.data.speed) for e, f in zip(rest, refine_jointly(
                    self.context(base), tuple(e.fitted_form() for e in rest), span_s), strict=True))
            elif not nonlinear:
                rest = tuple(e.with_fitted(refine_effect(self.context(base), e.fitted_form(), span_s, max_nfev=12),
                                           self.data.speed) for e in rest)
            else:  # the others' linear and input effects refitted without it, the laws held
                rest = self.refit_around_laws(base, rest)
            without = self.context(replace(model, effects=model.effects[:n0] + rest))
            if not self.improves(without, full):
                self._reject(eff, "only trades off against the other effects: the held-out part is not better with "
                             "it once all are refitted together")
                added = rest
                full = without
                break  # one removal per refit: the rest are judged again with the refit of the next run
        ivs: list[tuple[Effect, Intervals]] = []
        while added:
            ivs = self.joint_intervals(model, n0, added)
            unresolved = [(e, iv) for e, (_, iv) in zip(added, ivs, strict=True)
                          if self._nulls(e, iv) or self._at_bound(e, iv)]
            if not unresolved:
                break
            eff, iv = unresolved[0]  # the last one left too: an interval that holds its null is never reported
            nulls = self._nulls(eff, iv)
            self._reject(eff, "not resolved jointly with the other effects: " + (
                f"the interval of {', '.join(nulls)} holds its null once their uncertainty is counted" if nulls
                else self._at_bound(eff, iv)), iv)
            added = tuple(e for e in added if e is not eff)
            ivs = []
            if not nonlinear and len(added) > 1:
                added = tuple(e.with_fitted(f, self.data.speed) for e, f in zip(added, refine_jointly(
                    self.context(base), tuple(e.fitted_form() for e in added), span_s), strict=True))
        kept = [r for r in rounds if any(r.effect.label == e.label for e in added)]
        for r, (new_c, iv) in zip(kept, ivs, strict=True):
            r.effect, r.intervals = new_c, iv.as_dict()
        rounds[:] = kept
        return replace(model, effects=model.effects[:n0] + tuple(r.effect for r in kept))

    def joint_intervals(self, model: Model, n0: int, added: tuple[Effect, ...]) -> list[tuple[Effect, Intervals]]:
        """The added effects corrected for input noise (SIMEX of their joint fit; each with the others in the
        model when an element law is among them) and their 95 % intervals marginal over all the added effects'
        parameters (one Jacobian), not given the others' values."""
        base = replace(model, effects=model.effects[:n0])
        span_s = fit_span_s(*added)
        if len(added) == 1:
            return [self.corrected_with_intervals(self.context(base), added[0], span_s)]
        fitted = tuple(e.fitted_form() for e in added)
        corrected, extra = simex_correct_jointly(self.context(base), fitted, span_s)
        if extra is None or not all(self._in_bounds(c) for c in corrected):
            # an element law among them: each linear-stage effect corrected with the others in the model
            corrected, blocks = [], []
            for new, f in zip(added, fitted, strict=True):
                self.progress(f"intervals {new.label}")
                others = self.context(replace(model, effects=model.effects[:n0] + tuple(e for e in added
                                                                                         if e is not new)))
                c, ex = simex_correct(others, f, fit_span_s(new))
                ok = self._in_bounds(c)
                corrected.append(c if ok else f)
                blocks.append(ex if ok and ex is not None else np.zeros((f.vector().size,) * 2))
            extra = linalg.block_diag(*blocks)
        ivs = joint_parameter_intervals(self.context(base), tuple(corrected), span_s, extra)
        out = []
        for new, c, iv in zip(added, corrected, ivs, strict=True):
            full = new.with_fitted(c, self.data.speed)
            iv.derived = full.derived_intervals(iv.as_dict(), self.data.speed)
            out.append((full, iv))
        return out

    def correct_accepted_laws(self, model: Model, rounds: list[Round]) -> Model:
        """The accepted element laws corrected for input noise too (SIMEX once, at the end: for every candidate
        it would cost 6x), each with the other added effects in the model, and their intervals anew from one
        Jacobian over all added effects (the others keep theirs: they were corrected with the law in the model).
        A law whose corrected interval holds its null is removed as not resolved."""
        n0 = len(self.base_model.effects)
        added = list(model.effects[n0:])
        laws = [i for i, e in enumerate(added) if e.stage is Stage.ELEMENT]
        if not laws:
            return model
        assert len(rounds) == len(added)
        extras = [np.zeros((e.fitted_form().vector().size,) * 2) for e in added]
        for i in laws:
            self.progress(f"input-noise correction {added[i].label}")
            others = self.context(replace(model, effects=model.effects[:n0] + tuple(added[:i] + added[i + 1:])))
            c, ex = simex_correct(others, added[i].fitted_form(), fit_span_s(added[i]), element_laws=True)
            if ex is not None and self._in_bounds(c):
                added[i], extras[i] = added[i].with_fitted(c, self.data.speed), ex
        base = self.context(replace(model, effects=model.effects[:n0]))
        ivs = joint_parameter_intervals(base, tuple(e.fitted_form() for e in added), fit_span_s(*added),
                                        linalg.block_diag(*extras))
        drop = []
        for i in laws:
            ivs[i].derived = added[i].derived_intervals(ivs[i].as_dict(), self.data.speed)
            why = self._unresolved(added[i], ivs[i])
            if why:
                self._reject(added[i], f"once corrected for input noise: {why}", ivs[i])
                drop.append(i)
            else:
                rounds[i].effect, rounds[i].intervals = added[i], ivs[i].as_dict()
        keep = [i for i in range(len(added)) if i not in drop]
        rounds[:] = [rounds[i] for i in keep]
        return replace(model, effects=model.effects[:n0] + tuple(added[i] for i in keep))

    @classmethod
    def _unresolved(cls, effect: Effect, iv: Intervals) -> str:
        """Why an effect's intervals do not resolve it ("" when they do): a null value or a null contrast inside."""
        nulls = cls._nulls(effect, iv)
        if nulls:
            return f"interval contains the null value of {', '.join(nulls)}"
        if bound := cls._at_bound(effect, iv):
            return bound
        return next((f"not resolved: {meaning} within the interval" for a, null, meaning in effect.NULL_CONTRASTS
                     if iv.contrast_contains(dict(a), null)), "")

    @staticmethod
    def _nulls(effect: Effect, iv: Intervals) -> list[str]:
        """The fitted parameters whose interval holds their null value."""
        return [k for k in iv.names if effect.PARAMETERS[k].null is not None
                and iv.contains(k, float(effect.PARAMETERS[k].null))]  # type: ignore[arg-type]

    @staticmethod
    def _at_bound(effect: Effect, iv: Intervals) -> str:
        """Why a fitted parameter is not found ("" when none is): its value within :data:`AT_BOUND` of a
        bound of its parameter (relative, in log space for a log parameter) or its interval reaching one. A
        bound that is the null value is left to the null rule; a phase has none."""
        hits = []
        for k in iv.names:
            p, x = effect.PARAMETERS[k], float(getattr(effect, k))
            if p.circular:
                continue
            for b in (p.low, p.high):
                if b == p.null:
                    continue
                near = (abs(math.log(x / b)) <= math.log1p(AT_BOUND) if p.log and x > 0 and b > 0
                        else abs(x - b) <= AT_BOUND * max(abs(b), p.fit_scale))
                if near or iv.contains(k, b):
                    hits.append(f"{k} {x:.4g} {p.unit} [{', '.join(f'{v:.4g}' for v in iv.as_dict()[k])}] "
                                f"at its bound {b:g}")
        return f"a parameter at its bound, not a value the data give: {'; '.join(hits)}" if hits else ""

    @staticmethod
    def _in_bounds(effect: Effect) -> bool:
        return all(effect.PARAMETERS[k].check(v) is not None
                   for k, v in zip(effect.fitted_parameters(), effect.vector(), strict=True))

    def _reject(self, effect: Effect, why: str, iv: Intervals | None = None) -> None:
        self.rejected.append({"name": effect.name, "parameters": effect_parameters(effect), "reason": why,
                              **({"intervals": iv.as_dict()} if iv is not None else {})})

    def drop_traded_off(self, model: Model, ctx: Context, current: dict[str, Any], rounds: list[Round]
                        ) -> tuple[Model, Context, dict[str, Any]]:
        """Backward elimination: an earlier effect the held-out part does as well without (equally good, see
        :meth:`equally_good`) only traded off against a later one; it is removed."""
        n0 = len(self.base_model.effects)
        if len(model.effects) - n0 < 2:
            return model, ctx, current
        with_all = self.holdout_block_costs(ctx)
        for eff in model.effects[n0:-1]:
            self.progress(f"still needed? {eff.name}")
            c2 = self.context(replace(model, effects=tuple(e for e in model.effects if e is not eff)))
            if self.equally_good(self.holdout_block_costs(c2), with_all):
                self._reject(eff, f"trades off against {model.effects[-1].label}: the held-out part is as good "
                             "without it")
                rounds[:] = [r for r in rounds if r.effect is not eff]
                return c2.model, c2, self.errors(c2)
        return model, ctx, current

