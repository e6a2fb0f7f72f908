"""Selection: forward selection of effects. Every candidate is fitted on the training part and checked for
resolution (:meth:`Diagnosis.significant`); the best on the held-out part is added while it improves it
(:meth:`Diagnosis.improves`) and lowers the Bayesian information criterion on the training part; equally
good explanations go to the simpler kind, then to fewer parameters. At the end the added effects are
refitted together and any that only trades off is removed (:meth:`Diagnosis.joint_refit`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose.classify import ResidualStats, classify_residual, noise_only_residual_psd
from moto_vib_ros.analysis.diagnose.dictionary import (
    BASES,
    LINEAR_BASES,
    ElementResponses,
    StructuralResponses,
    element_dictionary,
    path_elements,
    structural_dictionary,
)
from moto_vib_ros.analysis.diagnose.element_fits import screen_element_effects
from moto_vib_ros.analysis.diagnose.fitters import (
    Context,
    Fit,
    fit_engine_harmonics,
    fit_rider_mass_scale,
    fit_sensor_time_offsets,
    fit_wheelbase_delay,
)
from moto_vib_ros.analysis.diagnose.locate import locate_residual
from moto_vib_ros.analysis.diagnose.refinement import (
    BLOCK_S,
    Intervals,
    parameter_intervals,
    refine_effect,
    refine_jointly,
    simex_correct,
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
    MIN_GAIN,
    NONLINEAR_FIT_SPAN_S,
    PATHS,
    PRIOR,
    PROMISE,
    QUICK_FIT_SPAN_S,
    REFINE_CANDIDATES,
    SIGNIFICANCE_T,
    STRUCTURAL_CANDIDATES,
    TIE,
    WARMUP_S,
)
from moto_vib_ros.analysis.diagnose.structural_fits import screen_structural_effects
from moto_vib_ros.analysis.validate import measured_curves, model_magnitude
from moto_vib_ros.dsp.spectra import log_band_grid
from moto_vib_ros.dynamics.frequency import goodness_of_fit
from moto_vib_ros.model import Model, load_model
from moto_vib_ros.model.effects import Effect, Stage
from moto_vib_ros.model.realisation import InputTransform, linear_part
from moto_vib_ros.recording.dataset import Ride, load_bag


class Diagnosis:
    """The state of one diagnosis run (see :func:`diagnose`)."""

    def __init__(self, ride: Ride, model: Model, fs: float = ANALYSIS_RATE_HZ,
                 progress: Callable[[str], None] | None = None) -> None:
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
        self.sample_period_s = {tp: float(np.median(np.diff(s.t))) for tp, s in ride.streams.items() if s.t.size > 1}

    def context(self, model: Model) -> Context:
        return Context(model, self.data, self.split, self.scorer, measured(model, self.data),
                       predict(model, self.data))

    def errors(self, ctx: Context) -> dict[str, Any]:
        """The issue's error figures on the held-out part, and per comparison."""
        nr = self.scorer.nrmse(ctx.meas, ctx.pred, self.split.hold)

        def pick(k: str) -> float | None:
            v = nr.get(f"road.{k}", nr.get(f"rider.{k}"))
            return round(v, 5) if v is not None else None

        out: dict[str, Any] = {"seat_nrmse": pick("seat"), "head_nrmse": pick("head"), "force_nrmse": pick("force")}
        out.update(self.curve_errors(ctx.model))
        out["by_comparison"] = {k: round(v, 5) for k, v in nr.items()}
        return out

    def curve_errors(self, model: Model) -> dict[str, float | None]:
        """eps (eq. 18) of the (equivalent linear) model's STH and AM against the measured curves."""
        out: dict[str, float | None] = {"sth_eps": None, "am_eps": None}
        try:
            curves = measured_curves(self.ride, log_band_grid(BAND_HZ[0], BAND_HZ[1], 30), inputs=InputTransform(model))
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

    def holdout_cost(self, ctx: Context) -> float:
        return self.scorer.cost(ctx.meas, ctx.pred, self.split.hold)

    def holdout_block_costs(self, ctx: Context) -> np.ndarray:
        """The held-out cost per BLOCK_S block (their mean is :meth:`holdout_cost`): for paired comparisons."""
        hold = self.split.hold
        blk = (np.arange(span_len(hold)) / self.data.fs // BLOCK_S).astype(int)
        total = np.zeros(max(int(span_len(hold) / self.data.fs // BLOCK_S), 1))  # whole blocks only
        inside = blk < total.size
        blk = np.where(inside, blk, 0)
        for key, p in ctx.pred.items():
            m = self.scorer.bp(ctx.meas[key.split(".")[1]][: p.size])[hold]
            r2 = (m - self.scorer.bp(p)[hold]) ** 2 / max(float(np.mean(m**2)), 1e-30)
            total += np.bincount(blk, r2 * inside, total.size) / np.bincount(blk, inside, total.size)
        return total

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

    def noise_cost(self, ctx: Context, key: str) -> float:
        """The held-out cost sensor noise alone would leave on comparison ``key`` (0 when no floor is read):
        the noise-only residual PSD (:func:`noise_only_residual_psd`) over the band, over the measured power."""
        if key not in self._noise_cost:
            side, out = key.split(".")
            psd = noise_only_residual_psd(ctx.model, self.data, side, out)
            cost = 0.0
            if psd is not None:
                f = np.linspace(BAND_HZ[0], BAND_HZ[1], 400)
                m = self.scorer.bp(ctx.meas[out])[self.split.hold]
                cost = float(np.trapezoid(psd(f), f) / max(np.mean(m**2), 1e-300))
            self._noise_cost[key] = cost
        return self._noise_cost[key]

    @staticmethod
    def equally_good(a: np.ndarray, best: np.ndarray) -> bool:
        """Whether ``a``'s held-out block costs are as good as the best's: within the noise (paired t below 2)
        or within TIE of it (a difference no one would act on, however consistent)."""
        d = a - best
        se = float(np.std(d, ddof=1) / math.sqrt(d.size)) if d.size > 1 else 0.0
        return bool(np.mean(d) <= max(2.0 * se, TIE * float(np.mean(best))))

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
        for path, (side, out) in PATHS.items():
            key = f"{side}.{out}"
            if key not in ctx.pred:
                continue
            if side == "road" and out != "seat" and "rider." + out in ctx.pred:
                continue  # the rider path covers head and force when the seat is measured
            realisation = "road" if side == "road" else "imu_seat"
            if realisation not in dicts:
                keys = [k for k in ctx.pred if k.startswith(side + ".")]
                # built on the linear part: the same for every model sharing it, offsets and delay
                cache_key = (realisation, stop, tuple(keys), repr(linear_part(ctx.model)), repr(inputs_tf.effects))
                if cache_key not in self._dictionaries:
                    self._dictionaries[cache_key] = element_dictionary(ctx.model, d, stop, realisation, keys)
                    netlist = {e.name for e in ctx.model.elements}  # an added element is not changed again
                    self._structural[cache_key] = structural_dictionary(
                        ctx.model, d, stop, realisation, keys,
                        [e for e in path_elements(ctx.model, realisation) if e in netlist])
                dicts[realisation] = self._dictionaries[cache_key]
                structural[realisation] = self._structural[cache_key]
            # Coherence is taken with the exogenous inputs: on the rider path the seat motion is partly
            # the rider's own doing (feedback), so a rider-made residual is coherent with it but not
            # with the road; the road is the instrument whenever it was measured.
            exo = ([T.ROAD_FRONT] + ([T.ROAD_REAR] if d.has_rear else [])) if d.has_road else [T.IMU_SEAT]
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
            quick.append((q, ctx.cost_of(ctx.model.with_effects(q), self._span(QUICK_FIT_SPAN_S))))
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
        for _, first_order, path in screen_structural_effects(ctx, self.structural):
            key = (first_order.name, str(first_order.target))
            if key in seen_s or per_path.get(path, 0) == STRUCTURAL_CANDIDATES:
                continue
            seen_s.add(key)
            per_path[path] = per_path.get(path, 0) + 1
            self.progress(f"refine {first_order.label}")
            eff = refine_effect(ctx, first_order, FIT_SPAN_S, max_nfev=12)
            fits.append(Fit(eff, ctx.cost_of(ctx.model.with_effects(eff))))
        return fits

    def _span(self, span_s: float) -> slice:
        fit = self.split.fit
        return slice(fit.start, min(fit.stop, fit.start + int(span_s * self.data.fs)))

    def significant(self, ctx: Context, effect: Effect) -> tuple[Effect, Intervals] | None:
        """The effect as far as the data resolve it, with its 95 % intervals; None when they do not.

        Not resolved: below the streams' resolution (:meth:`Effect.below_resolution`), a parameter's
        interval containing its null value, or a null contrast's (equal compression and rebound). An
        effect with optional parts keeps those that are resolved, refitted without the others.
        """
        if effect.below_resolution(self.sample_period_s):
            return self._reject(effect, "below the resolution of the streams (a tenth of a sample period)")
        span_s = NONLINEAR_FIT_SPAN_S if effect.stage is Stage.ELEMENT else FIT_SPAN_S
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
            nulls = [k for k in iv.names if iv.contains(k, float(effect.PARAMETERS[k].null))]  # type: ignore[arg-type]
        if nulls:
            return self._reject(effect, f"interval contains the null value of {', '.join(nulls)}", iv)
        for a, null, meaning in effect.NULL_CONTRASTS:
            if iv.contrast_contains(dict(a), null):
                return self._reject(effect, f"not resolved: {meaning} within the interval", iv)
        return effect, iv

    @staticmethod
    def corrected_with_intervals(ctx: Context, effect: Effect, span_s: float) -> tuple[Effect, Intervals]:
        """The fit corrected for input noise (SIMEX, linear-stage effects) and its 95 % intervals (derived
        parameters, e.g. a wheelbase from a delay and the speed, get theirs from the fitted ones)."""
        fitted = effect.fitted_form()
        corrected, extra = simex_correct(ctx, fitted, span_s)
        if not all(corrected.PARAMETERS[k].check(v) is not None for k, v in zip(
                corrected.fitted_parameters(), corrected.vector(), strict=True)):
            corrected, extra = fitted, None  # an extrapolation outside the bounds is no correction
        iv = parameter_intervals(ctx, corrected, span_s, extra)
        out = effect.with_fitted(corrected, ctx.data.speed)
        iv.derived = out.derived_intervals(iv.as_dict(), ctx.data.speed)
        return out, iv

    def joint_refit(self, model: Model, rounds: list[Round]) -> Model:
        """The added effects refitted all at once (one least squares over every fitted parameter), so no
        parameter keeps the compromise it made before a later effect explained its share; then each must
        still improve the held-out part over the model without it (:meth:`improves`), or it is removed as
        one that only traded off against the others. Intervals anew, each with the others in the model."""
        n0 = len(self.base_model.effects)
        if len(model.effects) - n0 < 2:
            return model
        base = replace(model, effects=model.effects[:n0])
        added = model.effects[n0:]
        span_s = NONLINEAR_FIT_SPAN_S if any(e.stage is Stage.ELEMENT for e in added) else FIT_SPAN_S
        self.progress("joint refit")
        if any(e.stage is Stage.ELEMENT for e in added):
            # a piecewise element law makes the joint finite-difference Jacobian rough: one effect at a time,
            # each with all the others in the model (one sweep in the order added)
            for i, eff in enumerate(added):
                others = self.context(replace(model, effects=model.effects[:n0] + added[:i] + added[i + 1:]))
                span_i = NONLINEAR_FIT_SPAN_S if eff.stage is Stage.ELEMENT else FIT_SPAN_S
                new = eff.with_fitted(refine_effect(others, eff.fitted_form(), span_i, max_nfev=12), self.data.speed)
                added = (*added[:i], new, *added[i + 1:])
        else:
            fitted = refine_jointly(self.context(base), tuple(e.fitted_form() for e in added), span_s)
            added = tuple(e.with_fitted(f, self.data.speed) for e, f in zip(added, fitted, strict=True))
        full = self.context(replace(model, effects=model.effects[:n0] + added))
        nonlinear = any(e.stage is Stage.ELEMENT for e in added)
        for eff in added:
            self.progress(f"still needed? {eff.name}")
            rest = tuple(e for e in added if e is not eff)
            if not nonlinear and len(rest) > 1:  # the others refitted without it: a trade-off shows
                rest = tuple(e.with_fitted(f, self.data.speed) for e, f in zip(rest, refine_jointly(
                    self.context(base), tuple(e.fitted_form() for e in rest), span_s), strict=True))
            elif not nonlinear:
                rest = tuple(e.with_fitted(refine_effect(self.context(base), e.fitted_form(), span_s, max_nfev=12),
                                           self.data.speed) for e in rest)
            without = self.context(replace(model, effects=model.effects[:n0] + rest))
            if not self.improves(without, full):
                self._reject(eff, "only trades off against the other effects: the held-out part is not better with "
                             "it once all are refitted together")
                added = rest
                full = without
                break  # one removal per refit: the rest are judged again with the refit of the next run
        kept: list[Round] = []
        for r, new in zip([r for r in rounds if any(r.effect.label == e.label for e in added)], added, strict=True):
            self.progress(f"intervals {new.label}")
            others = self.context(replace(model, effects=model.effects[:n0] + tuple(e for e in added if e is not new)))
            span = NONLINEAR_FIT_SPAN_S if new.stage is Stage.ELEMENT else FIT_SPAN_S
            new_c, iv = self.corrected_with_intervals(others, new, span)
            r.effect, r.intervals = new_c, iv.as_dict()
            kept.append(r)
        rounds[:] = kept
        return replace(model, effects=model.effects[:n0] + tuple(r.effect for r in kept))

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

    def run(self, max_effects: int = MAX_EFFECTS) -> DiagnosisResult:
        base_ctx = ctx = self.context(self.base_model)
        self.progress("residual statistics")
        stats_before, dictionaries = self.classify(ctx)
        before = current = self.errors(ctx)
        rounds: list[Round] = []
        model = self.base_model
        stats = stats_before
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
                    sig = self.significant(ctx, fit.effect)
                    if sig is None:
                        continue
                    eff, iv = sig
                    self.progress(f"held-out check {eff.name}")
                    c2 = self.context(model.with_effects(eff))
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
                bic1 = self.bic(c2, n_params + len(eff.fitted_parameters()))
                if not (self.improves(ctx, c2) and bic1 < bic0):
                    break
                errors_after = self.errors(c2)
                rounds.append(Round(eff, current, errors_after, hc, h2, bic0, bic1,
                                    [{"name": f.effect.name, "parameters": effect_parameters(f.effect),
                                      "fit_cost": round(f.cost_fit, 6)} for f in fits[:8]], iv.as_dict(),
                                    alternatives))
                model, ctx, current = c2.model, c2, errors_after
                model, ctx, current = self.drop_traded_off(model, ctx, current, rounds)
                self.progress("residual statistics")
                stats, dictionaries = self.classify(ctx)
                if all(s.residual_class == "noise" for s in stats.values()):
                    break
        if len(rounds) >= 2:
            model = self.joint_refit(model, rounds)
            ctx = self.context(model)
            current = self.errors(ctx)
            self.progress("residual statistics")
            stats, dictionaries = self.classify(ctx)
        after = current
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
        return DiagnosisResult(
            bag=self.data.path, synthetic=self.ride.synthetic,
            model_in=self.base_model, final_model=model, analysis_rate_hz=self.data.fs,
            split={"warmup_s": WARMUP_S, "train_s": round(span_len(self.split.train) / self.data.fs, 2),
                   "holdout_s": round(span_len(self.split.hold) / self.data.fs, 2)},
            rounds=rounds, error_before=before, error_after=after, stats_before=stats_before, stats_after=stats,
            verdict=verdict, run=self, base_ctx=base_ctx, final_ctx=ctx, residual_location=location,
            not_reported=self.rejected)


def diagnose(bag: str | Path, model: Model | None = None, progress: Callable[[str], None] | None = None,
             fs: float = ANALYSIS_RATE_HZ) -> DiagnosisResult:
    """Diagnose a bag (read once): the effects found, the errors before and after, the verdict."""
    return Diagnosis(load_bag(bag), model or load_model(), fs, progress).run()
