"""Selection: forward selection of effects. Every candidate is fitted on the training part and checked for
resolution (:meth:`Diagnosis.significant`); the best on the held-out part is added while it improves it
(:meth:`Diagnosis.improves`) and lowers the Bayesian information criterion on the training part; equally
good explanations go to the simpler kind, then to fewer parameters. At the end the added effects are
refitted together and any that only trades off is removed (:meth:`Diagnosis.joint_refit`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose import refinement
from moto_vib_ros.analysis.diagnose.classify import ResidualStats, classify_residual, noise_only_residual_psd
from moto_vib_ros.analysis.diagnose.comparisons import Comparison, Path
from moto_vib_ros.analysis.diagnose.dictionary import (
    BASES,
    LINEAR_BASES,
    ElementResponses,
    StructuralResponses,
    element_dictionary,
    structural_dictionary,
)
from moto_vib_ros.analysis.diagnose.element_fits import screen_element_effects
from moto_vib_ros.analysis.diagnose.finalise import without_worse
from moto_vib_ros.analysis.diagnose.fitters import (
    Context,
    Fit,
    fit_engine_harmonics,
    fit_rider_mass_scale,
    fit_sensor_gains,
    fit_sensor_lowpasses,
    fit_sensor_time_offsets,
    fit_wheelbase_delay,
    reform_lowpasses,
)
from moto_vib_ros.analysis.diagnose.judging import Judging
from moto_vib_ros.analysis.diagnose.locate import locate_residual
from moto_vib_ros.analysis.diagnose.refinement import (
    Intervals,
    fit_subspan,
    refine_effect,
)
from moto_vib_ros.analysis.diagnose.residuals import RideData, Scorer, Split, measured, predict, span_len
from moto_vib_ros.analysis.diagnose.result import DiagnosisResult, Round, effect_parameters
from moto_vib_ros.analysis.diagnose.settings import (
    ANALYSIS_RATE_HZ,
    BAND_HZ,
    CHECKED_CANDIDATES,
    CLASSIFY_SPAN_S,
    FIT_SPAN_S,
    MAX_EFFECTS,
    NONLINEAR_FIT_SPAN_S,
    PATHS,
    PRIOR,
    PROMISE,
    QUICK_FIT_SPAN_S,
    REFINE_CANDIDATES,
    STRUCTURAL_CANDIDATES,
    WARMUP_S,
)
from moto_vib_ros.analysis.diagnose.stationarity import stationarity
from moto_vib_ros.analysis.diagnose.structural_fits import screen_attached_bodies, screen_structural_effects
from moto_vib_ros.analysis.diagnose.tracks import parameter_tracks
from moto_vib_ros.analysis.validate import measured_curves, model_magnitude
from moto_vib_ros.dsp.plausibility import IMU_TOPICS, MODEL_BAND_TOP_HZ
from moto_vib_ros.dsp.spectra import log_band_grid
from moto_vib_ros.dynamics.frequency import goodness_of_fit
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import Effect, Stage
from moto_vib_ros.model.realisation import InputTransform, linear_part
from moto_vib_ros.recording.dataset import Ride


class Diagnosis(Judging):
    """The state of one diagnosis run (see :func:`diagnose`)."""

    def __init__(self, ride: Ride, model: Model, fs: float = ANALYSIS_RATE_HZ,
                 progress: Callable[[str], None] | None = None) -> None:
        ride.check_contract((*IMU_TOPICS, T.SEAT_FORCE, T.SPEED), MODEL_BAND_TOP_HZ,
                            "the model's band")  # never diagnose a sensor's unit
        self.ride = ride
        self.data = RideData(ride, fs)
        self.split = Split.of(self.data.t.size, fs)
        self.scorer = Scorer(self.data)
        self.base_model = model
        self.progress = progress or (lambda s: None)
        self._dictionaries: dict[tuple[Any, ...], list[ElementResponses]] = {}
        self._structural: dict[tuple[Any, ...], list[StructuralResponses]] = {}
        self.structural: list[StructuralResponses] = []
        self.rejected: list[dict[str, Any]] = []  # candidates not reported, and why (for the report)
        self._noise_cost: dict[str, float] = {}
        self._curves: dict[tuple, Any] = {}  # measured curves (or the ValueError) per stamp-offset key
        self.sample_period_s = {tp: float(np.median(np.diff(s.t))) for tp, s in ride.streams.items() if s.t.size > 1}

    def context(self, model: Model) -> Context:
        return Context(model, self.data, self.split, self.scorer, measured(model, self.data),
                       predict(model, self.data))

    def errors(self, ctx: Context) -> dict[str, Any]:
        """The error figures on the held-out part (NRMSE of seat, head and force), and per comparison."""
        nr = self.scorer.nrmse(ctx.meas, ctx.pred, self.split.hold)

        def pick(k: str) -> float | None:
            v = nr.get(Comparison(Path.ROAD, k), nr.get(Comparison(Path.RIDER, k)))
            return round(v, 5) if v is not None else None

        out: dict[str, Any] = {"seat_nrmse": pick("seat"), "head_nrmse": pick("head"), "force_nrmse": pick("force")}
        out.update(self.curve_errors(ctx.model))
        out["by_comparison"] = {str(k): round(v, 5) for k, v in nr.items()}
        return out

    def curve_errors(self, model: Model) -> dict[str, float | None]:
        """eps (eq. 18) of the (equivalent linear) model's STH and AM against the measured curves."""
        out: dict[str, float | None] = {"sth_eps": None, "am_eps": None}
        try:
            curves = self.measured_curves(InputTransform(model))
        except ValueError:
            return out
        for q in ("sth", "am"):
            est = curves.get(q)
            if est is None:
                continue
            ok = est.coherent(0.8)
            if ok.sum() >= 3:
                model_at = model_magnitude(model, q, est.freq_hz)  # the curve validate scores
                out[f"{q}_eps"] = round(goodness_of_fit(est.magnitude[ok], model_at[ok]), 5)
        return out

    def measured_curves(self, inputs: InputTransform) -> dict[str, Any]:
        """The ride's measured STH/AM/DPMI on the report's grid at the true sample times ``inputs`` gives,
        once per set of sensor effects (an hour's Welch estimate costs seconds; most effects
        leave them alone)."""
        topics = list(self.ride.streams)
        key = (inputs.clock_key(topics), tuple(sorted(inputs.filtered(topics).items())))
        if key not in self._curves:
            try:
                self._curves[key] = measured_curves(self.ride, log_band_grid(BAND_HZ[0], BAND_HZ[1], 30), inputs=inputs)
            except ValueError as exc:
                self._curves[key] = exc
        got = self._curves[key]
        if isinstance(got, ValueError):
            raise got
        return got

    def bic(self, ctx: Context, n_params: int) -> float:
        """BIC on the training part; effective samples 2 B T of the analysis band."""
        n_eff = 2 * (BAND_HZ[1] - BAND_HZ[0]) * span_len(self.split.train) / self.data.fs
        c = self.scorer.cost(ctx.meas, ctx.pred, self.split.train)
        return float(n_eff * math.log(max(c, 1e-300)) + n_params * math.log(n_eff))

    def classify(self, ctx: Context) -> tuple[dict[str, ResidualStats], list[ElementResponses]]:
        """Each path's residual class, and the element dictionaries built for it (screening reuses them)."""
        d = self.data
        stop = min(d.t.size, self.split.warm + int(CLASSIFY_SPAN_S * d.fs))
        seg = slice(self.split.warm, stop)
        nr = self.scorer.nrmse(ctx.meas, ctx.pred, seg)
        inputs_tf = InputTransform(ctx.model)
        stats = {}
        dicts: dict[str, list[ElementResponses]] = {}
        structural: dict[str, list[StructuralResponses]] = {}
        for path, key in PATHS.items():
            side, out = key.path, key.output
            if key not in ctx.pred:
                continue
            if side is Path.ROAD and out != "seat" and Comparison(Path.RIDER, out) in ctx.pred:
                continue  # the rider path covers head and force when the seat is measured
            realisation = side.realisation
            if realisation not in dicts:
                keys = [k for k in ctx.pred if k.path is side]
                # built on the linear part: the same for every model sharing it, offsets and delay
                cache_key = (realisation, stop, tuple(keys), repr(linear_part(ctx.model)), repr(inputs_tf.effects))
                if cache_key not in self._dictionaries:
                    self._dictionaries[cache_key] = element_dictionary(ctx.model, d, stop, realisation, keys)
                    self._structural[cache_key] = structural_dictionary(ctx.model, d, stop, realisation, keys)
                dicts[realisation] = self._dictionaries[cache_key]
                structural[realisation] = self._structural[cache_key]
            # Coherence is taken with the exogenous inputs: on the rider path the seat motion is partly
            # the rider's own doing (feedback), so a rider-made residual is coherent with it but not
            # with the road; the road is the instrument whenever it was measured.
            exo = [tp for tp in (Path.ROAD if d.has_road else Path.RIDER).drivers if d.has(tp)]
            inputs = [d.true(tp, inputs_tf, slice(0, stop))[seg] for tp in exo]
            floors = [d.noise_density(tp) for tp in exo]
            lin = [er.basis[b][key][seg] for er in dicts[realisation] for b in LINEAR_BASES]
            nl = [er.basis[b][key][seg] for er in dicts[realisation] for b in BASES if b not in LINEAR_BASES]
            resid = (ctx.meas[out] - ctx.pred[key])[seg]
            stats[path] = classify_residual(
                path, resid, inputs, d.fs, nr[key], noise_only_residual_psd(ctx.model, d, side, out), floors,
                np.column_stack(lin) if lin else np.zeros((resid.size, 0)),
                np.column_stack(nl) if nl else np.zeros((resid.size, 0)))
        self.structural = [sr for srs in structural.values() for sr in srs]
        return stats, [er for ers in dicts.values() for er in ers]

    def candidates(self, ctx: Context, stats: dict[str, ResidualStats], dictionaries: list[ElementResponses]
                   ) -> list[Fit]:
        fits: list[Fit] = []
        self.progress("wheelbase delay")
        f = fit_wheelbase_delay(ctx)
        if f:
            fits.append(f)
        self.progress("sensor time offsets")
        fits += fit_sensor_time_offsets(ctx)
        self.progress("sensor gains")
        fits += fit_sensor_gains(ctx)
        self.progress("sensor low-pass filters")
        fits += fit_sensor_lowpasses(ctx)
        self.progress("rider mass")
        f = fit_rider_mass_scale(ctx)
        if f:
            fits.append(f)
        road = stats.get("road_to_seat")
        if road is not None and road.peaks_hz:
            self.progress("engine harmonics")
            fits += fit_engine_harmonics(ctx, road.peaks_hz)
        self.progress("element effects")
        screened = screen_element_effects(ctx, dictionaries)
        best_other = min((f.cost_fit for f in fits), default=math.inf)
        total = ctx.fit_cost
        seen: set[tuple[str, str]] = set()
        promising = []
        for screened_cost, eff in screened:  # best first; an element screened on both paths counts once
            key = (eff.name, str(eff.target))
            # Integrating is what costs: only first-order fits that promise the gain selection asks
            # for and could beat what is already found. First order underrates a strong nonlinearity
            # (it ranks, it does not measure), so the best few distinct ones are integrated.
            if key in seen or screened_cost > (1 - PROMISE) * total or screened_cost > 1.2 * best_other:
                continue
            seen.add(key)
            promising.append(eff)
        # A short integrated fit of each ranks them (first order cannot); the best is refined in full.
        quick = []
        for eff in promising[:REFINE_CANDIDATES]:
            self.progress(f"screen {eff.label}")
            q = refine_effect(ctx, eff, QUICK_FIT_SPAN_S, max_nfev=4)
            quick_span = fit_subspan(self.split, self.data.fs, QUICK_FIT_SPAN_S)
            quick.append((q, ctx.cost_of(ctx.model.with_effects(q), quick_span)))
        if quick:
            eff = min(quick, key=lambda q: q[1])[0]
            self.progress(f"refine {eff.label}")
            eff = refine_effect(ctx, eff, NONLINEAR_FIT_SPAN_S, max_nfev=8)
            fits.append(Fit(eff, ctx.cost_of(ctx.model.with_effects(eff))))
        # Structural changes are ranked after the element screening, which compares its first-order costs
        # with the integrated ones of the fits above only (first order underrates a strong nonlinearity).
        self.progress("structural changes")
        seen_s: set[tuple[str, str]] = set()
        per_path: dict[str, int] = {}
        for _, first_order, path in screen_structural_effects(ctx, dictionaries, self.structural):
            key = (first_order.name, str(first_order.target))
            if key in seen_s or per_path.get(path, 0) == STRUCTURAL_CANDIDATES:
                continue
            seen_s.add(key)
            per_path[path] = per_path.get(path, 0) + 1
            self.progress(f"refine {first_order.label}")
            eff = refine_effect(ctx, first_order, FIT_SPAN_S, max_nfev=12)
            fits.append(Fit(eff, ctx.cost_of(ctx.model.with_effects(eff))))
        # a body on a mount, the best per path beside those (its three parameters would crowd the ranking)
        for screened_cost, first_order, _ in screen_attached_bodies(ctx, self.structural):
            if screened_cost > (1 - PROMISE) * ctx.fit_cost:
                continue
            self.progress(f"refine {first_order.label}")
            eff = refine_effect(ctx, first_order, FIT_SPAN_S, max_nfev=12)
            fits.append(Fit(eff, ctx.cost_of(ctx.model.with_effects(eff))))
        return fits

    def refit_with(self, model: Model, candidate: Effect) -> tuple[Model, Effect]:
        """``(model with its added effects refitted, candidate refitted)``: one least squares over the added
        effects and the candidate together; with element laws among them, over the others with the laws held
        (:meth:`refit_around_laws`); ``(model, candidate)`` unchanged in the first round or when all are laws."""
        n0 = len(self.base_model.effects)
        added = model.effects[n0:]
        both = (*added, candidate)
        if not added or all(e.stage is Stage.ELEMENT for e in both):
            return model, candidate
        self.progress(f"refit with {candidate.label}")
        base = replace(model, effects=model.effects[:n0])
        refitted = self.refit_around_laws(base, both)  # without laws: one least squares over all of them
        return replace(model, effects=model.effects[:n0] + refitted[:-1]), refitted[-1]

    def run(self, max_effects: int = MAX_EFFECTS) -> DiagnosisResult:
        base_ctx = ctx = self.context(self.base_model)
        self.progress("residual statistics")
        stats_before, dictionaries = self.classify(ctx)
        before = current = self.errors(ctx)
        rounds: list[Round] = []
        model = self.base_model
        stats = stats_before
        accepted = 0  # rounds accepted (drop_traded_off may remove some later)
        if any(s.residual_class != "noise" for s in stats_before.values()):
            for _ in range(max_effects):
                fits = self.candidates(ctx, stats, dictionaries)
                if not fits:
                    break
                fits.sort(key=lambda f: f.cost_fit)
                hc = self.holdout_cost(ctx)
                n_params = sum(len(e.fitted_parameters()) for e in model.effects)
                bic0 = self.bic(ctx, n_params)
                checked: list[tuple[float, Context, Effect, Intervals, np.ndarray]] = []
                for fit in fits[:CHECKED_CANDIDATES]:
                    if fit.cost_fit > 1.5 * fits[0].cost_fit or fit.cost_fit > (1 - PROMISE) * ctx.fit_cost:
                        break
                    # the effects already added refitted with the candidate: what one of them absorbed of the
                    # candidate's share (a delay that took up a clock offset) is given back, whatever the order
                    rest, cand = self.refit_with(model, fit.effect)
                    # the held-out check of the plain fit first: the intervals and their input-noise
                    # correction cost dozens of integrations, wasted on a candidate that does not help
                    if not self.improves(ctx, self.context(rest.with_effects(cand))):
                        self._reject(cand, "does not improve the held-out part (10 % of the cost above noise, "
                                     "paired t >= 3 over 3 s blocks)")
                        continue
                    sig = self.significant(ctx if rest is model else self.context(rest), cand)
                    if sig is None:
                        continue
                    eff, iv = sig
                    self.progress(f"held-out check {eff.name}")
                    c2 = self.context(rest.with_effects(eff))
                    if worse := self.made_worse(base_ctx, c2):  # never an output worse than the model given
                        self._reject(eff, f"leaves {', '.join(worse)} worse on the held-out part than the model "
                                     "given, beyond the noise of its 3 s blocks", iv)
                        continue
                    checked.append((self.holdout_cost(c2), c2, eff, iv, self.holdout_block_costs(c2)))
                if not checked:
                    break
                # Equally good explanations (within the noise of the held-out blocks): the simpler kind
                # (PRIOR: a changed element before a new one, linear before nonlinear), then fewer parameters.
                best = min(checked, key=lambda c: c[0])
                tied = [c for c in checked if self.equally_good(c[4], best[4])]
                h2, c2, eff, iv, _ = min(tied, key=lambda c: (PRIOR.index(c[2].name), len(c[2].fitted_parameters()),
                                                              c[0]))
                alternatives = [{"name": c[2].name, "parameters": effect_parameters(c[2]),
                                 "holdout_cost": round(c[0], 6)} for c in tied if c[2] is not eff]
                alternatives += [a for f in fits if f.effect.label == eff.label for a in f.same_in_band()]
                bic1 = self.bic(c2, n_params + len(eff.fitted_parameters()))
                if not (self.improves(ctx, c2) and bic1 < bic0):
                    break
                errors_after = self.errors(c2)
                n0 = len(self.base_model.effects)
                for r, refitted in zip(rounds, c2.model.effects[n0:-1], strict=True):
                    r.effect = refitted  # the earlier effects as refitted with this one
                rounds.append(Round(eff, current, errors_after, hc, h2, bic0, bic1,
                                    [{"name": f.effect.name, "parameters": effect_parameters(f.effect),
                                      "fit_cost": round(f.cost_fit, 6)} for f in fits[:8]], iv.as_dict(),
                                    alternatives))
                model, ctx, current = c2.model, c2, errors_after
                accepted += 1
                model, ctx, current = self.drop_traded_off(model, ctx, current, rounds)
                self.progress("residual statistics")
                stats, dictionaries = self.classify(ctx)
                if all(s.residual_class == "noise" for s in stats.values()):
                    break
        joint = len(rounds) >= 2 or accepted > len(rounds)  # several added, or one left of several
        model = reform_lowpasses(self.context, len(self.base_model.effects), model, rounds)
        if joint:
            model = self.joint_refit(model, rounds, alone_again=len(rounds) == 1)
        if laws := refinement.SIMEX_ACCEPTED_LAWS and any(r.effect.stage is Stage.ELEMENT for r in rounds):
            model = self.correct_accepted_laws(model, rounds)
        if joint or laws:
            ctx = self.context(model)
            current = self.errors(ctx)
            self.progress("residual statistics")
            stats, dictionaries = self.classify(ctx)
        if rounds and self.made_worse(base_ctx, ctx):  # never an accepted set worse than the model given
            model, ctx = without_worse(self, base_ctx, model, ctx, rounds)
            current, (stats, dictionaries) = self.errors(ctx), self.classify(ctx)
        if all(s.residual_class == "noise" for s in stats_before.values()):
            verdict = "no_significant_residual"
        elif rounds and all(s.residual_class == "noise" for s in stats.values()):
            verdict = "explained"
        elif rounds:
            verdict = "partially_explained"
        else:
            verdict = "unexplained"
        location = (locate_residual(ctx, stats, dictionaries, self.structural)
                    if verdict in ("unexplained", "partially_explained") else [])
        warm, fs = self.split.warm, self.data.fs
        since = float(self.data.t[warm]) - self.ride.start_s  # the test's first block, from the ride's start
        steady = {k: stationarity(c.meas, c.pred, c.scorer, warm, fs, since, self.noise_power(c)) for k, c in
                  (("before", base_ctx), ("after", ctx))}
        self.progress("parameter tracks")
        tracks = parameter_tracks(self.ride, self.base_model, model.effects[len(self.base_model.effects):], fs)
        return DiagnosisResult(
            bag=self.data.path, synthetic=self.ride.synthetic,
            model_in=self.base_model, final_model=model, analysis_rate_hz=self.data.fs,
            split={"warmup_s": WARMUP_S, "train_s": round(span_len(self.split.train) / self.data.fs, 2),
                   "holdout_s": round(span_len(self.split.hold) / self.data.fs, 2)},
            rounds=rounds, error_before=before, error_after=current, stats_before=stats_before, stats_after=stats,
            verdict=verdict, run=self, base_ctx=base_ctx, final_ctx=ctx, residual_location=location,
            not_reported=self.rejected, stationarity=steady, tracks=tracks)

