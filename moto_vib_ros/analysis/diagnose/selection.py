"""Selection: the stages of one diagnosis in turn (:class:`Diagnosis`), forward selection of effects. Each
round every source proposes its candidates, the best few are judged (:class:`~.judging.Judge`), and the
best on the held-out part is added while it improves it and lowers the Bayesian information criterion on
the training part; equally good explanations go to the simpler kind, then to fewer parameters. At the end
the added effects are refitted together and any that only trades off is removed (:mod:`.finalise`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from moto_vib_ros.analysis.diagnose import fit_space
from moto_vib_ros.analysis.diagnose.context import Context
from moto_vib_ros.analysis.diagnose.finalise import correct_accepted_laws, joint_refit, without_worse
from moto_vib_ros.analysis.diagnose.judging import Judge
from moto_vib_ros.analysis.diagnose.kinds.sensor_lowpass import reform_lowpasses
from moto_vib_ros.analysis.diagnose.locate import locate_residual
from moto_vib_ros.analysis.diagnose.problem import Problem
from moto_vib_ros.analysis.diagnose.residuals import span_len
from moto_vib_ros.analysis.diagnose.result import DiagnosisResult, Round, effect_parameters
from moto_vib_ros.analysis.diagnose.settings import (
    ANALYSIS_RATE_HZ,
    CHECK_WITHIN,
    CHECKED_CANDIDATES,
    MAX_EFFECTS,
    PRIOR,
    PROMISE,
    REPORTED_CANDIDATES,
    SIMEX_ACCEPTED_LAWS,
    WARMUP_S,
)
from moto_vib_ros.analysis.diagnose.sources import propose
from moto_vib_ros.analysis.diagnose.stages import Characterisation, Checked, Choice
from moto_vib_ros.analysis.diagnose.tracks import parameter_tracks
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import Stage
from moto_vib_ros.recording.dataset import Ride


class Diagnosis:
    """One diagnosis of a ride: the stages of :mod:`moto_vib_ros.analysis.diagnose` in turn, over the ride's
    :class:`~.problem.Problem` and one :class:`~.judging.Judge` (which keeps what is not reported, and why)."""

    def __init__(self, ride: Ride, model: Model, fs: float = ANALYSIS_RATE_HZ,
                 progress: Callable[[str], None] | None = None) -> None:
        self.problem = Problem(ride, model, fs, progress)
        self.judge = Judge(self.problem)

    def select(self, ctx: Context, char: Characterisation, base_ctx: Context, model: Model,
               current: dict[str, Any]) -> Choice | None:
        """One round of forward selection: every source's candidates, the best few judged, and of those that
        pass the best on the held-out part, the simpler kind among equally good ones; ``None`` when none
        passes or the best does not lower the BIC."""
        p = self.problem
        fits = propose(ctx, char, p.progress)
        if not fits:
            return None
        fits.sort(key=lambda f: f.cost_fit)
        n_params = sum(len(fit_space.fitted_parameters(e)) for e in model.effects)
        bic0 = p.bic(ctx, n_params)
        checked: list[Checked] = []
        for fit in fits[:CHECKED_CANDIDATES]:
            if fit.cost_fit > CHECK_WITHIN * fits[0].cost_fit or fit.cost_fit > (1 - PROMISE) * ctx.fit_cost:
                break
            if (j := self.judge(ctx, base_ctx, model, fit)).checked is not None:
                checked.append(j.checked)
        if not checked:
            return None
        # Compared by the held-out cost above each one's own noise-only cost (the model's error, which input
        # noise does not shrink: Problem.excess_block_costs). Equally good explanations (within the noise of
        # the held-out blocks): the simpler kind (PRIOR: a changed element before a new one, linear before
        # nonlinear), then fewer parameters.
        best = min(checked, key=lambda c: float(np.mean(c.excess_blocks)))
        tied = [c for c in checked if p.equally_good(c.excess_blocks, best.excess_blocks, best.holdout_cost)]
        chosen = min(tied, key=lambda c: (PRIOR.index(c.effect.name), len(fit_space.fitted_parameters(c.effect)),
                                          float(np.mean(c.excess_blocks))))
        eff = chosen.effect
        alternatives = [{"name": c.effect.name, "parameters": effect_parameters(c.effect),
                         "holdout_cost": round(c.holdout_cost, 6)} for c in tied if c is not chosen]
        alternatives += [a for f in fits if f.effect.label == eff.label for a in f.same_in_band()]
        chosen_ctx = p.context(chosen.model)
        bic1 = p.bic(chosen_ctx, n_params + len(fit_space.fitted_parameters(eff)))
        if not (p.improves(ctx, chosen_ctx) and bic1 < bic0):
            return None
        candidates = [{"name": f.effect.name, "parameters": effect_parameters(f.effect),
                       "fit_cost": round(f.cost_fit, 6)} for f in fits[:REPORTED_CANDIDATES]]
        return Choice(Round(eff, current, p.errors(chosen_ctx), p.holdout_cost(ctx), chosen.holdout_cost, bic0,
                            bic1, candidates, chosen.intervals.as_dict(), alternatives), chosen_ctx)

    def run(self, max_effects: int = MAX_EFFECTS) -> DiagnosisResult:
        """evaluate the model given, characterise its residual, then rounds of :meth:`select` (propose, judge,
        choose) while the residual is more than noise, and :meth:`finalise`."""
        p = self.problem
        base_ctx = ctx = p.context(p.base_model)
        p.progress("residual statistics")
        char_before = char = p.characterise(ctx)
        before = current = p.errors(ctx)
        rounds: list[Round] = []
        model = p.base_model
        accepted = 0  # rounds accepted (drop_traded_off may remove some later)
        if not char_before.noise_only:
            for _ in range(max_effects):
                choice = self.select(ctx, char, base_ctx, model, current)
                if choice is None:
                    break
                n0 = len(p.base_model.effects)
                for earlier, refitted in zip(rounds, choice.ctx.model.effects[n0:-1], strict=True):
                    earlier.effect = refitted  # the earlier effects as refitted with this one
                rounds.append(choice.round)
                model, ctx, current = choice.ctx.model, choice.ctx, choice.round.error_after
                accepted += 1
                model, ctx, current = self.judge.drop_traded_off(model, ctx, current, rounds)
                p.progress("residual statistics")
                char = p.characterise(ctx)
                char_before = char_before.statistics_only()  # its dictionaries served round 1
                if char.noise_only:
                    break
        result = self.finalise(base_ctx, char_before, before, model, ctx, char, current, rounds, accepted)
        del char, char_before, ctx  # the last round's dictionaries, before the ride is read again window by window
        p.forget_dictionaries()
        return self.over_time(result)

    def over_time(self, result: DiagnosisResult) -> DiagnosisResult:
        """``result`` with the residual's stationarity before and after, and each found parameter's track."""
        p = self.problem
        steady = p.stationarity(result.base_ctx, result.final_ctx)
        p.progress("parameter tracks")
        model = result.final_model
        tracks = parameter_tracks(p.ride, p.base_model, model.effects[len(p.base_model.effects):], p.data.fs)
        return replace(result, stationarity=steady, tracks=tracks)

    def finalise(self, base_ctx: Context, char_before: Characterisation, before: dict[str, Any], model: Model,
                 ctx: Context, char: Characterisation, current: dict[str, Any], rounds: list[Round], accepted: int
                 ) -> DiagnosisResult:
        """The added effects refitted together (and the low-pass forms chosen again), the accepted laws
        corrected for input noise, never an accepted set worse than the model given; then the verdict and where
        the residual left lives."""
        p = self.problem
        joint = len(rounds) >= 2 or accepted > len(rounds)  # several added, or one left of several
        model = reform_lowpasses(p.context, len(p.base_model.effects), model, rounds)
        if joint:
            model = joint_refit(self.judge, model, rounds, alone_again=len(rounds) == 1)
        if laws := SIMEX_ACCEPTED_LAWS and any(r.effect.stage is Stage.ELEMENT for r in rounds):
            model = correct_accepted_laws(self.judge, model, rounds)
        if joint or laws:
            ctx = p.context(model)
            current = p.errors(ctx)
            p.progress("residual statistics")
            char = p.characterise(ctx)
        if rounds and p.made_worse(base_ctx, ctx):  # never an accepted set worse than the model given
            model, ctx = without_worse(self.judge, base_ctx, model, ctx, rounds)
            current, char = p.errors(ctx), p.characterise(ctx)
        if char_before.noise_only:
            verdict = "no_significant_residual"
        elif rounds and char.noise_only:
            verdict = "explained"
        elif rounds:
            verdict = "partially_explained"
        else:
            verdict = "unexplained"
        location = (locate_residual(ctx, char.stats, list(char.elements), list(char.structural))
                    if verdict in ("unexplained", "partially_explained") else [])
        return DiagnosisResult(
            bag=p.data.path, synthetic=p.ride.synthetic,
            model_in=p.base_model, final_model=model, analysis_rate_hz=p.data.fs,
            split={"warmup_s": WARMUP_S, "train_s": round(span_len(p.split.train) / p.data.fs, 2),
                   "holdout_s": round(span_len(p.split.hold) / p.data.fs, 2)},
            rounds=rounds, error_before=before, error_after=current, stats_before=char_before.stats,
            stats_after=char.stats, verdict=verdict, base_ctx=base_ctx, final_ctx=ctx,
            measured_curves=p.curves_of(model), segments=p.segments(), residual_location=location,
            not_reported=self.judge.rejected)
