"""The problem a diagnosis solves (its first stage, *prepare*): the ride on the analysis grid, its split into
warm-up, training and held-out parts, and the measures every later stage takes of a model on it: its
predictions and errors (*evaluate*, :meth:`Problem.context`, :meth:`Problem.errors`), its residual's class
(*characterise*, :meth:`Problem.characterise`), and the held-out comparisons between two models
(:meth:`Problem.improves`, :meth:`Problem.made_worse`, :meth:`Problem.equally_good`)."""

from __future__ import annotations

import functools
import math
import weakref
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose.classify import classify_residual, noise_only_residual_psd
from moto_vib_ros.analysis.diagnose.comparisons import MEASURED, Comparison, Path
from moto_vib_ros.analysis.diagnose.context import (
    Context,
)
from moto_vib_ros.analysis.diagnose.dictionary import (
    BASES,
    LINEAR_BASES,
    ElementResponses,
    StructuralResponses,
    element_dictionary,
    structural_dictionary,
)
from moto_vib_ros.analysis.diagnose.refinement import (
    BLOCK_S,
)
from moto_vib_ros.analysis.diagnose.residuals import (
    RideData,
    Scorer,
    Split,
    band_power_gain,
    head,
    measured,
    predict,
    span_len,
)
from moto_vib_ros.analysis.diagnose.settings import (
    ANALYSIS_RATE_HZ,
    BAND_HZ,
    CLASSIFY_SPAN_S,
    MIN_GAIN,
    NOISE_COST_POINTS,
    PATHS,
    SIGNIFICANCE_T,
    TIE,
    WORSE_T,
)
from moto_vib_ros.analysis.diagnose.stages import Characterisation
from moto_vib_ros.analysis.diagnose.stationarity import Stationarity, stationarity
from moto_vib_ros.analysis.validate import measured_curves, model_magnitude, validation_grid
from moto_vib_ros.dsp.plausibility import IMU_TOPICS, MODEL_BAND_TOP_HZ
from moto_vib_ros.dynamics.frequency import goodness_of_fit
from moto_vib_ros.model import Model
from moto_vib_ros.model.realisation import InputTransform, linear_part
from moto_vib_ros.model.regimes import regimes
from moto_vib_ros.recording.dataset import Ride


class Problem:
    """One ride and the model given, prepared for diagnosis; the measures of any model on it."""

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
        self._noise_cost: dict[tuple[Comparison, str], float] = {}  # per comparison and model
        self._measured: weakref.WeakValueDictionary[tuple[Any, ...], np.ndarray] = weakref.WeakValueDictionary()
        self._curves: dict[tuple, Any] = {}  # measured curves (or the ValueError) per stamp-offset key
        self.sample_period_s = {tp: float(np.median(np.diff(s.t))) for tp, s in ride.streams.items() if s.t.size > 1}

    def context(self, model: Model) -> Context:
        return Context(model, self.data, self.split, self.scorer, self.measurements(model),
                       predict(model, self.data))

    def measurements(self, model: Model) -> dict[str, np.ndarray]:
        """The measured outputs as ``model``'s sensor effects read them, the same arrays for every live context
        whose sensors read alike (an hour's are 11.5 MB each, and their band-passes as many again)."""
        key = InputTransform(model).clock_key([MEASURED[k] for k in self.data.measured])
        got = {k: self._measured.get((key, k)) for k in self.data.measured}
        if any(v is None for v in got.values()):
            got = measured(model, self.data)
            for k, v in got.items():
                self._measured[(key, k)] = v
        return got  # type: ignore[return-value]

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
        curves = self.curves_of(model)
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
                self._curves[key] = measured_curves(self.ride, validation_grid(), inputs=inputs)
            except ValueError as exc:
                self._curves[key] = exc
        got = self._curves[key]
        if isinstance(got, ValueError):
            raise got
        return got

    def curves_of(self, model: Model) -> dict[str, Any]:
        """:meth:`measured_curves` at the true sample times ``model`` gives; empty when the ride has none."""
        try:
            return self.measured_curves(InputTransform(model))
        except ValueError:
            return {}

    def segments(self) -> dict[str, Any]:
        """The ride's time lines and stamp jumps for the report, when its stamps jump (empty otherwise)."""
        ride = self.ride
        if not ride.segments:
            return {}
        return {"segments": ride.segments_summary(), "stamp_jumps": ride.stamp_jumps,
                "segments_note": ride.segments_note()}

    def bic(self, ctx: Context, n_params: int) -> float:
        """BIC on the training part; effective samples 2 B T of the analysis band."""
        n_eff = 2 * (BAND_HZ[1] - BAND_HZ[0]) * span_len(self.split.train) / self.data.fs
        c = self.scorer.cost(ctx.meas, ctx.pred, self.split.train)
        return float(n_eff * math.log(max(c, 1e-300)) + n_params * math.log(n_eff))

    def characterise(self, ctx: Context) -> Characterisation:
        """Each path's residual class, with the element and structural dictionaries built for it (the
        candidate sources reuse them)."""
        d = self.data
        stop = min(d.t.size, self.split.warm + int(CLASSIFY_SPAN_S * d.fs))
        seg = slice(self.split.warm, stop)
        nr = self.scorer.nrmse(ctx.meas, ctx.pred, seg)
        inputs_tf = InputTransform(ctx.model)
        stats = {}
        dicts: dict[str, list[ElementResponses]] = {}
        structural: list[Callable[[], list[StructuralResponses]]] = []
        used: set[tuple[Any, ...]] = set()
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
                dicts[realisation] = self._dictionaries[cache_key]
                used.add(cache_key)
                structural.append(functools.partial(self._structural_dictionary, cache_key, ctx.model, stop,
                                                    realisation, keys))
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
        # only this characterisation's dictionaries are kept: an earlier model's are 50 MB a path, not asked again
        self._dictionaries = {k: v for k, v in self._dictionaries.items() if k in used}
        self._structural = {k: v for k, v in self._structural.items() if k in used}
        return Characterisation(stats, tuple(er for ers in dicts.values() for er in ers), tuple(structural))

    def forget_dictionaries(self) -> None:
        """Drop the element and structural dictionaries kept for the candidate sources."""
        self._dictionaries.clear()
        self._structural.clear()

    def _structural_dictionary(self, cache_key: tuple[Any, ...], model: Model, stop: int, realisation: str,
                               keys: list[Comparison]) -> list[StructuralResponses]:
        if cache_key not in self._structural:
            self._structural[cache_key] = structural_dictionary(model, self.data, stop, realisation, keys)
        return self._structural[cache_key]

    def stationarity(self, before: Context, after: Context) -> dict[str, Stationarity]:
        """Whether one model holds all through the ride, before and after the effects found
        (:func:`~.stationarity.stationarity` from the first block after the warm-up; times from the ride's
        first sample; the sensors' floor of the first regime, where the model has several)."""
        warm, fs = self.split.warm, self.data.fs
        since = float(self.data.t[warm]) - self.ride.start_s
        return {k: stationarity(c.meas, c.pred, c.scorer, warm, fs, since,
                                self.noise_power(replace(c, model=regimes(c.model)[0].model)))
                for k, c in (("before", before), ("after", after))}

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
        """The held-out cost sensor noise alone would leave on comparison ``key`` under ``ctx``'s model (0 when
        no floor is read): the noise-only residual PSD (:func:`noise_only_residual_psd`) through the band-pass's
        own power gain (:func:`band_power_gain`), over the measured power."""
        cache_key = (key, repr(ctx.model))
        if cache_key not in self._noise_cost:
            out = key.output
            psd = noise_only_residual_psd(ctx.model, self.data, key.path, out)
            cost = 0.0
            if psd is not None:
                f = np.geomspace(BAND_HZ[0] / 10, min(self.data.fs / 2, 5 * BAND_HZ[1]), NOISE_COST_POINTS)
                m = self.scorer.bp(ctx.meas[out])[self.split.hold]
                cost = float(np.trapezoid(psd(f) * band_power_gain(f, self.data.fs), f) / max(np.mean(m**2), 1e-300))
            self._noise_cost[cache_key] = cost
        return self._noise_cost[cache_key]

    def excess_block_costs(self, ctx: Context) -> np.ndarray:
        """The held-out block costs above what sensor noise alone leaves under ``ctx``'s model: an estimate of
        the model's own error. With noisy inputs a model G leaves ``|H - G|^2 S_u + N_y + |G|^2 N_u`` (errors in
        variables); the last two are its noise-only cost, so the excess is ``|H - G|^2 S_u``, least for the
        true H, while the raw cost favours a G shrunk towards zero by the input noise."""
        return self.holdout_block_costs(ctx) - sum(self.noise_cost(ctx, k) for k in ctx.pred)

    def noise_power(self, ctx: Context) -> dict[Comparison, float]:
        """Per comparison the band-passed residual power sensor noise alone leaves (:meth:`noise_cost` times the
        held-out measured power)."""
        hold = self.split.hold
        return {k: self.noise_cost(ctx, k) * float(np.mean(self.scorer.bp(ctx.meas[k.output])[hold] ** 2))
                for k in ctx.pred}

    @staticmethod
    def equally_good(a: np.ndarray, best: np.ndarray, cost: float | None = None) -> bool:
        """Whether ``a``'s held-out block costs (or excess costs) are as good as the best's: within the noise
        (paired t below 2) or within TIE of the best's cost (``cost``, default the mean of ``best``: a
        difference no one would act on, however consistent)."""
        d = a - best
        se = float(np.std(d, ddof=1) / math.sqrt(d.size)) if d.size > 1 else 0.0
        return bool(np.mean(d) <= max(2.0 * se, TIE * (float(np.mean(best)) if cost is None else cost)))
