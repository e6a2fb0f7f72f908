"""A ride of several regimes: where the model stops fitting, each part diagnosed, one model of the whole ride.

A rider who changes posture half-way, a passenger who gets off, a tyre changed at a stop: after the effects
found on the whole ride, the residual may still change during it (:mod:`.stationarity`). The ride is then cut
around the change (outside its 95 % interval), each part at least MIN_PART_S long is diagnosed on its own with
the model given, and what each part finds becomes an effect of that part: ``until_s`` / ``from_s`` at the
moment found (:mod:`moto_vib_ros.model.regimes`). An effect found alike in both parts (the same kind and
target, each value inside the other's interval) is one of the whole ride. A model given with timed effects is
diagnosed regime by regime the same way.

The errors before and after are those of the parts' own held-out stretches, their relative costs weighted by
the stretches' lengths: each part's effects were fitted on its first part, so nothing is scored where it was
fitted. The verdict is explained when every part is explained or has nothing to explain.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from moto_vib_ros.analysis.diagnose import fit_space
from moto_vib_ros.analysis.diagnose.problem import Problem
from moto_vib_ros.analysis.diagnose.residuals import span_len
from moto_vib_ros.analysis.diagnose.result import DiagnosisResult, Round
from moto_vib_ros.analysis.diagnose.selection import Diagnosis
from moto_vib_ros.analysis.diagnose.settings import ANALYSIS_RATE_HZ
from moto_vib_ros.analysis.diagnose.stationarity import ChangePoint
from moto_vib_ros.dynamics.blas import one_blas_thread
from moto_vib_ros.model import Model, load_model
from moto_vib_ros.model.effects import Effect
from moto_vib_ros.model.netlist import TimedEffect
from moto_vib_ros.model.regimes import RegimeError, check_timed, regimes
from moto_vib_ros.recording.dataset import Ride, load_bag

__all__ = ["MIN_PART_S", "Part", "diagnose", "diagnose_ride"]

MIN_PART_S = 40.0  # as the tracks' windows: every stream covers the 30 s a diagnosis needs


@dataclass(frozen=True)
class Part:
    """One regime of the ride, ``start_s`` to ``end_s`` [s after its start], diagnosed on ``window``."""

    start_s: float
    end_s: float
    window: tuple[float, float]  # the stretch diagnosed (start, end) [s after the ride's start]
    result: DiagnosisResult
    problem: Problem  # the part as diagnosed, on which the whole ride's model is judged too

    @property
    def new_effects(self) -> tuple[Effect, ...]:
        return self.result.final_model.effects[len(self.result.model_in.effects):]

    @property
    def holdout_s(self) -> float:
        return span_len(self.problem.split.hold) / self.problem.data.fs

    def to_dict(self) -> dict[str, Any]:
        r = self.result
        return {"from_s": round(self.start_s, 2), "until_s": None if math.isinf(self.end_s) else round(self.end_s, 2),
                "diagnosed_s": [round(self.window[0], 2), round(self.window[1], 2)], "verdict": r.verdict,
                "effects": r.effects, "error_before": r.error_before, "error_after": r.error_after,
                "not_reported": r.not_reported}


def diagnose(bag: str | Path, model: Model | None = None, progress: Callable[[str], None] | None = None,
             fs: float = ANALYSIS_RATE_HZ, window: tuple[float, float | None] | None = None) -> DiagnosisResult:
    """Diagnose a bag (read once): the effects found, the errors before and after, the verdict; ``window``:
    ``(start_s, duration_s or None)`` of the ride only, from its first sample (one regime of several)."""
    with one_blas_thread():  # small matrices: a BLAS thread pool only costs (dynamics/blas.py)
        return diagnose_ride(load_bag(bag).window(*(window or (0.0,))), model or load_model(), fs, progress)


def diagnose_ride(ride: Ride, model: Model, fs: float = ANALYSIS_RATE_HZ,
                  progress: Callable[[str], None] | None = None) -> DiagnosisResult:
    """:class:`~.selection.Diagnosis` of the ride, or of its regimes when the model given has several or the
    residual after the effects found changes during the ride."""
    first, end = ride.span_s  # [s after the ride's start]: a part of a ride (--start) starts later
    if model.timed:
        given = regimes(model)
        problem = Problem(ride, given[0].model, fs, progress)  # the whole ride's data, split and scorer
        specs = [(r.start_s, r.end_s, (max(r.start_s, first), min(r.end_s, end)), r.model) for r in given
                 if r.end_s > first and r.start_s < end]  # the regimes this ride (or part of one) reaches
        whole = None
    else:
        run = Diagnosis(ride, model, fs, progress)
        problem, whole = run.problem, run.run()
        change = _change(whole)
        if change is None:
            return whole
        lo, hi = change.interval_s
        if lo - first < MIN_PART_S or end - hi < MIN_PART_S:
            return _noted(whole, f"parts of {lo - first:.0f} s and {end - hi:.0f} s either side of the change at "
                          f"{change.at_s:.1f} s: too short to diagnose apart (at least {MIN_PART_S:g} s each)")
        at = round(change.at_s, 2)  # as the report gives it: the moment is known to a block (3 s)
        specs = [(0.0, at, (first, lo), model), (at, math.inf, (hi, end), model)]
    parts = []
    for start, stop, (a, b), m in specs:
        if b - a < MIN_PART_S:
            raise RegimeError(f"{ride.path}: the regime from {start:g} s is {b - a:.0f} s of ride; expected at "
                              f"least {MIN_PART_S:g} s to diagnose it")
        if progress:
            progress(f"the part from {a:.0f} s")
        sub = Diagnosis(ride.window(a, b - a), m, fs, progress)
        parts.append(Part(start, stop, (a, b), sub.run(), sub.problem))
    timed = _timed(model, parts)
    if whole is not None and (why := _not_better(whole, parts, timed.notes)):
        return _noted(whole, why)
    return _combined(problem, model, parts, whole, timed)


def _not_better(whole: DiagnosisResult, parts: list[Part], notes: list[dict[str, Any]]) -> str:
    """Why the parts diagnosed apart do not replace the whole ride's result ('' when they do): they find
    nothing, find what no realisation switches mid-ride, or do no better on their own held-out stretches than
    the whole ride's model (never an output worse than the one-model result)."""
    if not any(p.new_effects for p in parts):
        return "its parts diagnosed apart find nothing either"
    if notes:
        return (f"its parts find {', '.join(str(n['name']) + ':' + str(n['target']) for n in notes)} apart, which "
                "no realisation switches mid-ride (a sensor's effect, or one that adds a node; see the tracks)")
    better = False
    for p in parts:
        problem = p.problem
        one_model = problem.context(whole.final_model)
        if problem.made_worse(one_model, p.result.final_ctx):
            return f"the part from {p.window[0]:.0f} s does worse on its held-out stretch than the whole ride's model"
        better = better or problem.improves(one_model, p.result.final_ctx)
    return "" if better else "no part does better on its held-out stretch than the whole ride's model"


def _change(result: DiagnosisResult) -> ChangePoint | None:
    """The change the augmented model still shows, the most certain of the comparisons' (None if stationary)."""
    after = result.stationarity.get("after")
    if after is None or after.stationary or result.verdict == "no_significant_residual":
        return None
    return min(after.changes, key=lambda c: (c.p_value, -max(c.ratio, 1 / c.ratio)))


def _noted(result: DiagnosisResult, why: str) -> DiagnosisResult:
    note = {"name": "regimes", "target": None, "parameters": {}, "reason": f"the ride was not split: {why}"}
    return replace(result, not_reported=[*result.not_reported, note])


def _same(a: Round, b: Round) -> bool:
    """The same effect in both parts: kind and target, and each value inside the other's interval."""
    if a.effect.label != b.effect.label:
        return False
    for k in fit_space.fitted_parameters(a.effect):
        va, vb = getattr(a.effect, k), getattr(b.effect, k)
        ia, ib = a.intervals.get(k), b.intervals.get(k)
        if vb is None or not (ia and ib and ia[0] <= vb <= ia[1] and ib[0] <= va <= ib[1]):
            return False
    return True


def _combined(problem: Problem, model: Model, parts: list[Part], whole: DiagnosisResult | None,
              timed: _PartEffects) -> DiagnosisResult:
    """One result of the parts: their effects timed to their regimes, one model of the whole ride."""
    rounds, notes = timed.rounds, timed.notes
    final = replace(model, effects=model.effects + tuple(timed.whole_ride), timed=tuple(timed.timed))
    base_ctx = problem.context(model)
    ctx = problem.context(final)
    steady = problem.stationarity(base_ctx, ctx)
    verdicts = [p.result.verdict for p in parts]
    if all(v == "no_significant_residual" for v in verdicts):
        verdict = "no_significant_residual"
    elif not notes and all(v in ("explained", "no_significant_residual") for v in verdicts):
        verdict = "explained"
    elif any(v in ("explained", "partially_explained") for v in verdicts):
        verdict = "partially_explained"
    else:
        verdict = "unexplained"
    first = parts[0].result
    stats_after = {k: next((p.result.stats_after[k] for p in parts if k in p.result.stats_after
                            and p.result.stats_after[k].residual_class != "noise"), s)
                   for k, s in first.stats_after.items()}
    return DiagnosisResult(
        bag=problem.data.path, synthetic=problem.ride.synthetic, model_in=model, final_model=final,
        analysis_rate_hz=problem.data.fs, split=first.split, rounds=rounds,
        error_before=_pooled(parts, "error_before"), error_after=_pooled(parts, "error_after"),
        stats_before=whole.stats_before if whole else first.stats_before, stats_after=stats_after, verdict=verdict,
        base_ctx=base_ctx, final_ctx=ctx, measured_curves=problem.curves_of(final), segments=problem.segments(),
        residual_location=[],
        not_reported=[*notes, *(n for p in parts for n in p.result.not_reported)], stationarity=steady, tracks=[],
        regimes={"whole_ride": None if whole is None else {
                     "verdict": whole.verdict, "effects": [r.effect.label for r in whole.rounds]},
                 "parts": [p.to_dict() for p in parts]})


@dataclass(frozen=True)
class _PartEffects:
    """The parts' rounds as effects of the whole ride's model."""

    rounds: list[Round]  # as reported, each with the part it acts on
    timed: list[TimedEffect]  # the model's own timed effects, then the parts'
    whole_ride: list[Effect]  # found alike in every part
    notes: list[dict[str, Any]]  # found in one part, and no realisation switches them mid-ride


def _timed(model: Model, parts: list[Part]) -> _PartEffects:
    """The parts' rounds as effects of their regimes, or of the whole ride where every part found them alike."""
    rounds: list[Round] = []
    timed: list[TimedEffect] = list(model.timed)
    whole_ride: list[Effect] = []
    notes: list[dict[str, Any]] = []
    used: set[int] = set()
    part_rounds = [(p, r) for p in parts for r in p.result.rounds]
    for i, (p, r) in enumerate(part_rounds):
        if i in used:
            continue
        twins = [j for j, (q, s) in enumerate(part_rounds) if j > i and q is not p and _same(r, s)]
        if twins and len(twins) == len(parts) - 1:  # alike in every part: an effect of the whole ride
            used.update(twins)
            whole_ride.append(r.effect)
            rounds.append(replace(r))
            continue
        te = TimedEffect(r.effect, p.start_s, p.end_s)
        try:
            check_timed(replace(model, timed=(*timed, te)), model.name)
        except RegimeError as exc:
            notes.append({"name": r.effect.name, "target": r.effect.target, "parameters": dict(r.effect.parameters()),
                          "reason": f"found in the part from {p.start_s:g} s only, and not realised there: {exc}"})
            continue
        timed.append(te)
        rounds.append(replace(r, from_s=p.start_s, until_s=None if math.isinf(p.end_s) else p.end_s))
    return _PartEffects(rounds, timed, whole_ride, notes)


def _pooled(parts: list[Part], which: str) -> dict[str, Any]:
    """The parts' held-out errors as one: relative costs (NRMSE^2) and eps weighted by the stretches' lengths."""
    out: dict[str, Any] = {}
    weights = [p.holdout_s for p in parts]
    errs = [getattr(p.result, which) for p in parts]
    for key in ("seat_nrmse", "head_nrmse", "force_nrmse", "sth_eps", "am_eps"):
        vals = [(w, e.get(key)) for w, e in zip(weights, errs, strict=True) if e.get(key) is not None]
        if not vals:
            out[key] = None
            continue
        total = sum(w for w, _ in vals)
        mean = (sum(w * v**2 for w, v in vals) / total) ** 0.5 if key.endswith("nrmse") else sum(
            w * v for w, v in vals) / total
        out[key] = round(mean, 5)
    comps = {k for e in errs for k in e.get("by_comparison", {})}
    out["by_comparison"] = {k: round((sum(w * e["by_comparison"][k] ** 2 for w, e in zip(weights, errs, strict=True)
                                          if k in e.get("by_comparison", {}))
                                      / sum(w for w, e in zip(weights, errs, strict=True)
                                            if k in e.get("by_comparison", {}))) ** 0.5, 5) for k in sorted(comps)}
    return out
