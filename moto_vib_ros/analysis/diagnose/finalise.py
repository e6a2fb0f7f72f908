"""The last stage of a diagnosis (*finalise*): the effects added refitted together, so that none keeps the
compromise it made before a later one explained its share, and one that only trades off removed; their
intervals from one Jacobian over all of them, with the input-noise correction (the accepted element laws
corrected at the end only); and never an accepted set of effects worse than the model given."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy import linalg

from moto_vib_ros.analysis.diagnose import fit_space
from moto_vib_ros.analysis.diagnose.context import Context
from moto_vib_ros.analysis.diagnose.judging import Judge
from moto_vib_ros.analysis.diagnose.refinement import (
    Intervals,
    fit_span_s,
    joint_parameter_intervals,
    refine_effect,
    refine_jointly,
    simex_correct,
    simex_correct_jointly,
)
from moto_vib_ros.analysis.diagnose.result import Round
from moto_vib_ros.analysis.diagnose.settings import FIT_NFEV
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import Effect, Stage

__all__ = ["correct_accepted_laws", "joint_intervals", "joint_refit", "without_worse"]


def joint_refit(judge: Judge, model: Model, rounds: list[Round], alone_again: bool = False) -> Model:
    """The added effects refitted all at once (one least squares over every fitted parameter), so no
    parameter keeps the compromise it made before a later effect explained its share; then each must still
    improve the held-out part over the model without it (:meth:`~.problem.Problem.improves`), or it is
    removed as one that only traded off against the others. Intervals anew, marginal over every added
    effect's parameters (:func:`~.refinement.joint_parameter_intervals`); an effect whose joint interval holds
    its null is removed. ``alone_again``: one effect is left of several (the others dropped), fitted and
    judged with them: it is refitted and judged alone the same way."""
    n0 = len(judge.problem.base_model.effects)
    if len(model.effects) - n0 < (1 if alone_again else 2):
        return model
    added = model.effects[n0:]
    laws, span_s = any(e.stage is Stage.ELEMENT for e in added), fit_span_s(*added)  # of the set as added
    judge.problem.progress("joint refit")
    added = _refitted_together(judge, model, n0, added)
    added = _without_a_trade_off(judge, model, n0, added, laws, span_s)
    added, ivs = _resolved_jointly(judge, model, n0, added, laws, span_s)
    kept = [r for r in rounds if any(r.effect.label == e.label for e in added)]
    for r, (new_c, iv) in zip(kept, ivs, strict=True):
        r.effect, r.intervals = new_c, iv.as_dict()
    rounds[:] = kept
    return replace(model, effects=model.effects[:n0] + tuple(r.effect for r in kept))


def _refit_without_laws(judge: Judge, base: Model, effects: tuple[Effect, ...], span_s: float) -> tuple[Effect, ...]:
    """``effects`` (none an element law) refitted together on ``base``: one least squares."""
    fitted = refine_jointly(judge.problem.context(base), tuple(fit_space.fitted_form(e) for e in effects), span_s)
    return tuple(fit_space.with_fitted(e, f, judge.problem.data.speed) for e, f in zip(effects, fitted, strict=True))


def _refitted_together(judge: Judge, model: Model, n0: int, added: tuple[Effect, ...]) -> tuple[Effect, ...]:
    """The added effects refitted together; with an element law among them one at a time, each with all the
    others in the model (a piecewise law makes the joint finite-difference Jacobian rough), in the order added."""
    if not any(e.stage is Stage.ELEMENT for e in added):
        return _refit_without_laws(judge, replace(model, effects=model.effects[:n0]), added, fit_span_s(*added))
    for i, eff in enumerate(added):
        others = judge.problem.context(replace(model, effects=model.effects[:n0] + added[:i] + added[i + 1:]))
        refit = refine_effect(others, fit_space.fitted_form(eff), fit_span_s(eff), max_nfev=FIT_NFEV)
        new = fit_space.with_fitted(eff, refit, judge.problem.data.speed)
        added = (*added[:i], new, *added[i + 1:])
    return added


def _without_a_trade_off(judge: Judge, model: Model, n0: int, added: tuple[Effect, ...], nonlinear: bool,
                         span_s: float) -> tuple[Effect, ...]:
    """``added`` less the first effect the held-out part is not better with once the others are refitted
    without it (one removal per refit: the rest are judged again by the next refit)."""
    base = replace(model, effects=model.effects[:n0])
    full = judge.problem.context(replace(model, effects=model.effects[:n0] + added))
    for eff in added:
        judge.problem.progress(f"still needed? {eff.name}")
        rest = tuple(e for e in added if e is not eff)
        if not nonlinear and len(rest) > 1:  # the others refitted without it: a trade-off shows
            rest = _refit_without_laws(judge, base, rest, span_s)
        elif not nonlinear:
            ctx, speed = judge.problem.context(base), judge.problem.data.speed
            rest = tuple(fit_space.with_fitted(e, refine_effect(ctx, fit_space.fitted_form(e), span_s,
                                                                max_nfev=FIT_NFEV), speed) for e in rest)
        else:  # the others' linear and input effects refitted without it, the laws held
            rest = judge.refit_around_laws(base, rest)
        without = judge.problem.context(replace(model, effects=model.effects[:n0] + rest))
        if not judge.problem.improves(without, full):
            judge.reject(eff, "only trades off against the other effects: the held-out part is not better with "
                         "it once all are refitted together")
            return rest
    return added


def _resolved_jointly(judge: Judge, model: Model, n0: int, added: tuple[Effect, ...], nonlinear: bool,
                      span_s: float) -> tuple[tuple[Effect, ...], list[tuple[Effect, Intervals]]]:
    """The added effects whose joint intervals resolve them, with those intervals: one that holds its null or
    reaches a bound is removed (the last one left too) and the rest refitted and judged again."""
    base = replace(model, effects=model.effects[:n0])
    ivs: list[tuple[Effect, Intervals]] = []
    while added:
        ivs = joint_intervals(judge, model, n0, added)
        unresolved = [(e, iv) for e, (_, iv) in zip(added, ivs, strict=True)
                      if judge.nulls(e, iv) or judge.at_bound(e, iv)]
        if not unresolved:
            break
        eff, iv = unresolved[0]
        nulls = judge.nulls(eff, iv)
        judge.reject(eff, "not resolved jointly with the other effects: " + (
            f"the interval of {', '.join(nulls)} holds its null once their uncertainty is counted" if nulls
            else judge.at_bound(eff, iv)), iv)
        added = tuple(e for e in added if e is not eff)
        ivs = []
        if not nonlinear and len(added) > 1:
            added = _refit_without_laws(judge, base, added, span_s)
    return added, ivs


def joint_intervals(judge: Judge, model: Model, n0: int, added: tuple[Effect, ...]) -> list[tuple[Effect, Intervals]]:
    """The added effects corrected for input noise (SIMEX of their joint fit; each with the others in the
    model when an element law is among them) and their 95 % intervals marginal over all the added effects'
    parameters (one Jacobian), not given the others' values."""
    base = replace(model, effects=model.effects[:n0])
    span_s = fit_span_s(*added)
    if len(added) == 1:
        return [judge.corrected_with_intervals(judge.problem.context(base), added[0], span_s)]
    fitted = tuple(fit_space.fitted_form(e) for e in added)
    corrected, extra = simex_correct_jointly(judge.problem.context(base), fitted, span_s)
    if extra is None or not all(judge.in_bounds(c) for c in corrected):
        # an element law among them: each linear-stage effect corrected with the others in the model
        corrected, blocks = [], []
        for new, f in zip(added, fitted, strict=True):
            judge.problem.progress(f"intervals {new.label}")
            others = judge.problem.context(replace(model, effects=model.effects[:n0] + tuple(e for e in added
                                                                                     if e is not new)))
            c, ex = simex_correct(others, f, fit_span_s(new))
            ok = judge.in_bounds(c)
            corrected.append(c if ok else f)
            blocks.append(ex if ok and ex is not None else np.zeros((fit_space.vector(f).size,) * 2))
        extra = linalg.block_diag(*blocks)
    ivs = joint_parameter_intervals(judge.problem.context(base), tuple(corrected), span_s, extra)
    out = []
    for new, c, iv in zip(added, corrected, ivs, strict=True):
        full = fit_space.with_fitted(new, c, judge.problem.data.speed)
        iv.derived = fit_space.derived_intervals(full, iv.as_dict(), judge.problem.data.speed)
        out.append((full, iv))
    return out


def correct_accepted_laws(judge: Judge, model: Model, rounds: list[Round]) -> Model:
    """The accepted element laws corrected for input noise too (SIMEX once, at the end: for every candidate
    it would cost 6x), each with the other added effects in the model, and their intervals anew from one
    Jacobian over all added effects (the others keep theirs: they were corrected with the law in the model).
    A law whose corrected interval holds its null is removed as not resolved."""
    n0 = len(judge.problem.base_model.effects)
    added = list(model.effects[n0:])
    laws = [i for i, e in enumerate(added) if e.stage is Stage.ELEMENT]
    if not laws:
        return model
    assert len(rounds) == len(added)
    extras = [np.zeros((fit_space.vector(fit_space.fitted_form(e)).size,) * 2) for e in added]
    for i in laws:
        judge.problem.progress(f"input-noise correction {added[i].label}")
        others = judge.problem.context(replace(model, effects=model.effects[:n0] + tuple(added[:i] + added[i + 1:])))
        c, ex = simex_correct(others, fit_space.fitted_form(added[i]), fit_span_s(added[i]), element_laws=True)
        if ex is not None and judge.in_bounds(c):
            added[i], extras[i] = fit_space.with_fitted(added[i], c, judge.problem.data.speed), ex
    base = judge.problem.context(replace(model, effects=model.effects[:n0]))
    ivs = joint_parameter_intervals(base, tuple(fit_space.fitted_form(e) for e in added), fit_span_s(*added),
                                    linalg.block_diag(*extras))
    drop = []
    for i in laws:
        ivs[i].derived = fit_space.derived_intervals(added[i], ivs[i].as_dict(), judge.problem.data.speed)
        why = judge.unresolved(added[i], ivs[i])
        if why:
            judge.reject(added[i], f"once corrected for input noise: {why}", ivs[i])
            drop.append(i)
        else:
            rounds[i].effect, rounds[i].intervals = added[i], ivs[i].as_dict()
    keep = [i for i in range(len(added)) if i not in drop]
    rounds[:] = [rounds[i] for i in keep]
    return replace(model, effects=model.effects[:n0] + tuple(added[i] for i in keep))


def without_worse(judge: Judge, base_ctx: Context, model: Model, ctx: Context, rounds: list[Round]
                  ) -> tuple[Model, Context]:
    """The accepted set without its last-added effects, one at a time, until no comparison's held-out error is
    worse than with the model given beyond its noise band (:meth:`~.problem.Problem.made_worse`); each one
    removed goes to ``not_reported`` saying so."""
    n0 = len(judge.problem.base_model.effects)
    while rounds and (worse := judge.problem.made_worse(base_ctx, ctx)):
        last = rounds.pop()
        judge.reject(last.effect, f"the accepted set leaves {', '.join(worse)} worse on the held-out part than "
                     "the model given, beyond the noise of its 3 s blocks: the last one added is taken out")
        model = replace(model, effects=model.effects[:n0] + tuple(e for e in model.effects[n0:]
                                                                  if e.label != last.effect.label))
        ctx = judge.problem.context(model)
    return model, ctx
