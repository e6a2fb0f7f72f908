"""Judging a candidate (*judge*): refitted with the effects added before it, then held out, resolved (95 %
intervals with the input-noise correction, no null inside, no parameter at its bound) and never worse than
the model given; a :class:`~.stages.Judgement` either way, and :attr:`Judge.rejected` the record of what is
not reported and why."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from moto_vib_ros.analysis.diagnose import fit_space
from moto_vib_ros.analysis.diagnose.context import Context, Fit
from moto_vib_ros.analysis.diagnose.kinds import kind_of
from moto_vib_ros.analysis.diagnose.problem import Problem
from moto_vib_ros.analysis.diagnose.refinement import (
    Intervals,
    fit_span_s,
    parameter_intervals,
    refine_effect,
    refine_jointly,
    simex_correct,
)
from moto_vib_ros.analysis.diagnose.result import Round, effect_parameters
from moto_vib_ros.analysis.diagnose.settings import (
    AT_BOUND,
    BAND_HZ,
    FIT_NFEV,
)
from moto_vib_ros.analysis.diagnose.stages import Checked, Judgement
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import Effect, Stage


class Judge:
    """What decides whether a fitted effect is reported (*judge*), and the record of what is not and why."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        self.rejected: list[dict[str, Any]] = []  # candidates not reported, and why (for the report)

    def significant(self, ctx: Context, effect: Effect) -> tuple[Effect, Intervals] | None:
        """The effect as far as the data resolve it, with its 95 % intervals; None when they do not.

        Not resolved: below the streams' resolution (:attr:`~.kinds.base.Kind.below_resolution`), outside what the band
        tells apart (:attr:`~.kinds.base.Kind.outside_band`: a body whose mount resonates above it), a parameter's
        interval containing its null value, or a null contrast's (equal compression and rebound). An
        effect with optional parts keeps those that are resolved, refitted without the others.
        """
        kind = kind_of(effect)
        if kind.below_resolution(effect, self.problem.sample_period_s):
            return self.reject(effect, "below the resolution of the streams (a tenth of a sample period)")
        if (why := kind.outside_band(effect, BAND_HZ)) is not None:
            return self.reject(effect, f"not resolved in the band: {why}")
        span_s = fit_span_s(effect)
        self.problem.progress(f"intervals {effect.label}")
        effect, iv = self.corrected_with_intervals(ctx, effect, span_s)
        nulls = self.nulls(effect, iv)
        if effect.OPTIONAL_PARTS and nulls:
            keep = [k for k in iv.names if k not in nulls]
            if not keep:
                return self.reject(effect, f"every interval contains its null ({', '.join(nulls)})", iv)
            effect = refine_effect(ctx, fit_space.reduced(effect, keep), span_s, max_nfev=FIT_NFEV)
            effect, iv = self.corrected_with_intervals(ctx, effect, span_s)
        why = self.unresolved(effect, iv)
        if why:
            return self.reject(effect, why, iv)
        return effect, iv

    @staticmethod
    def corrected_with_intervals(ctx: Context, effect: Effect, span_s: float, element_laws: bool | None = None
                                 ) -> tuple[Effect, Intervals]:
        """The fit corrected for input noise (SIMEX: linear-stage effects; element laws with ``element_laws``)
        and its 95 % intervals (derived parameters, e.g. a wheelbase from a delay and the speed, get theirs
        from the fitted ones)."""
        fitted = fit_space.fitted_form(effect)
        corrected, extra = simex_correct(ctx, fitted, span_s, element_laws)
        if not Judge.in_bounds(corrected):
            corrected, extra = fitted, None  # an extrapolation outside the bounds is no correction
        iv = parameter_intervals(ctx, corrected, span_s, extra)
        out = fit_space.with_fitted(effect, corrected, ctx.data.speed)
        iv.derived = fit_space.derived_intervals(out, iv.as_dict(), ctx.data.speed)
        return out, iv

    def refit_around_laws(self, base: Model, effects: tuple[Effect, ...]) -> tuple[Effect, ...]:
        """``effects`` with the non-element ones refitted together (one least squares) and the element laws held
        in the model as they are: a delay or clock that took up a law's share gives it back, at the cost of
        integrating the law in every evaluation (a joint Jacobian through a piecewise law would be rough)."""
        laws = tuple(e for e in effects if e.stage is Stage.ELEMENT)
        free = [i for i, e in enumerate(effects) if e.stage is not Stage.ELEMENT]
        if not free:
            return effects
        ctx = self.problem.context(replace(base, effects=base.effects + laws))
        fitted = refine_jointly(ctx, tuple(fit_space.fitted_form(effects[i]) for i in free), fit_span_s(*effects))
        out = list(effects)
        for i, f in zip(free, fitted, strict=True):
            out[i] = fit_space.with_fitted(effects[i], f, self.problem.data.speed)
        return tuple(out)

    def refit_with(self, model: Model, candidate: Effect) -> tuple[Model, Effect]:
        """``(model with its added effects refitted, candidate refitted)``: one least squares over the added
        effects and the candidate together; with element laws among them, over the others with the laws held
        (:meth:`refit_around_laws`); ``(model, candidate)`` unchanged in the first round or when all are laws."""
        n0 = len(self.problem.base_model.effects)
        added = model.effects[n0:]
        both = (*added, candidate)
        if not added or all(e.stage is Stage.ELEMENT for e in both):
            return model, candidate
        self.problem.progress(f"refit with {candidate.label}")
        base = replace(model, effects=model.effects[:n0])
        refitted = self.refit_around_laws(base, both)  # without laws: one least squares over all of them
        return replace(model, effects=model.effects[:n0] + refitted[:-1]), refitted[-1]

    def __call__(self, ctx: Context, base_ctx: Context, model: Model, fit: Fit) -> Judgement:
        """One candidate of a round: refitted with the effects added before it, then held out, resolved
        (:meth:`significant`: intervals with the input-noise correction) and never worse than the model given."""
        # the effects already added refitted with the candidate: what one of them absorbed of the candidate's
        # share (a delay that took up a clock offset) is given back, whatever the order
        rest, cand = self.refit_with(model, fit.effect)
        n_rejected = len(self.rejected)
        # the held-out check of the plain fit first: the intervals and their input-noise correction cost
        # dozens of integrations, wasted on a candidate that does not help
        if not self.problem.improves(ctx, self.problem.context(rest.with_effects(cand))):
            self.reject(cand, "does not improve the held-out part (10 % of the cost above noise, paired t >= 3 "
                         "over 3 s blocks)")
        elif (sig := self.significant(ctx if rest is model else self.problem.context(rest), cand)) is not None:
            eff, iv = sig
            self.problem.progress(f"held-out check {eff.name}")
            c2 = self.problem.context(rest.with_effects(eff))
            if worse := self.problem.made_worse(base_ctx, c2):  # never an output worse than the model given
                self.reject(eff, f"leaves {', '.join(worse)} worse on the held-out part than the model given, "
                             "beyond the noise of its 3 s blocks", iv)
            else:
                return Judgement(fit.effect, Checked(eff, iv, c2.model, self.problem.holdout_cost(c2),
                                                     self.problem.excess_block_costs(c2)))
        reason = self.rejected[-1]["reason"] if len(self.rejected) > n_rejected else "not reported"
        return Judgement(fit.effect, None, reason)

    def drop_traded_off(self, model: Model, ctx: Context, current: dict[str, Any], rounds: list[Round]
                        ) -> tuple[Model, Context, dict[str, Any]]:
        """Backward elimination: an earlier effect the held-out part does as well without (equally good, see
        :meth:`~.problem.Problem.equally_good`) only traded off against a later one; it is removed."""
        n0 = len(self.problem.base_model.effects)
        if len(model.effects) - n0 < 2:
            return model, ctx, current
        with_all = self.problem.excess_block_costs(ctx)  # each model's error above its own noise-only cost
        cost = self.problem.holdout_cost(ctx)
        for eff in model.effects[n0:-1]:
            self.problem.progress(f"still needed? {eff.name}")
            c2 = self.problem.context(replace(model, effects=tuple(e for e in model.effects if e is not eff)))
            if self.problem.equally_good(self.problem.excess_block_costs(c2), with_all, cost):
                self.reject(eff, f"trades off against {model.effects[-1].label}: the held-out part is as good "
                             "without it")
                rounds[:] = [r for r in rounds if r.effect is not eff]
                return c2.model, c2, self.problem.errors(c2)
        return model, ctx, current

    @classmethod
    def unresolved(cls, effect: Effect, iv: Intervals) -> str:
        """Why an effect's intervals do not resolve it ("" when they do): a null value or a null contrast inside."""
        nulls = cls.nulls(effect, iv)
        if nulls:
            return f"interval contains the null value of {', '.join(nulls)}"
        if bound := cls.at_bound(effect, iv):
            return bound
        return next((f"not resolved: {c.meaning} within the interval" for c in kind_of(effect).null_contrasts
                     if iv.contrast_contains(dict(c.coefficients), c.null)), "")

    @staticmethod
    def nulls(effect: Effect, iv: Intervals) -> list[str]:
        """The fitted parameters whose interval holds their null value."""
        return [k for k in iv.names if effect.PARAMETERS[k].null is not None
                and iv.contains(k, float(effect.PARAMETERS[k].null))]  # type: ignore[arg-type]

    @staticmethod
    def at_bound(effect: Effect, iv: Intervals) -> str:
        """Why a fitted parameter is not found ("" when none is): its value within :data:`AT_BOUND` of a
        bound of its parameter (relative, in log space for a log parameter) or its interval reaching one. A
        bound that is the null value is left to the null rule; a phase has none."""
        hits = []
        kind = kind_of(effect)
        for k in iv.names:
            p, h, x = effect.PARAMETERS[k], kind.hint(k), float(getattr(effect, k))
            if p.circular:
                continue
            for b in (p.low, p.high):
                if b == p.null:
                    continue
                near = (abs(math.log(x / b)) <= math.log1p(AT_BOUND) if h.log and x > 0 and b > 0
                        else abs(x - b) <= AT_BOUND * max(abs(b), h.scale))
                if near or iv.contains(k, b):
                    hits.append(f"{k} {x:.4g} {p.unit} [{', '.join(f'{v:.4g}' for v in iv.as_dict()[k])}] "
                                f"at its bound {b:g}")
        return f"a parameter at its bound, not a value the data give: {'; '.join(hits)}" if hits else ""

    @staticmethod
    def in_bounds(effect: Effect) -> bool:
        return all(effect.PARAMETERS[k].check(v) is not None
                   for k, v in zip(fit_space.fitted_parameters(effect), fit_space.vector(effect), strict=True))

    def reject(self, effect: Effect, why: str, iv: Intervals | None = None) -> None:
        self.rejected.append({"name": effect.name, "parameters": effect_parameters(effect), "reason": why,
                              **({"intervals": iv.as_dict()} if iv is not None else {})})
