"""The live pipeline's monitors: the running STH and AM (of the model's predictions and of the measurements)
and the rider's running ISO 2631-1 exposure, each published at its own period of stamp time."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.dsp.iso2631 import EIGHT_HOURS_S, RunningExposure
from moto_vib_ros.dsp.spectra import RunningTransferEstimator, log_band_grid
from moto_vib_ros.live.publications import Publication
from moto_vib_ros.live.running_spectra import GridResampler, PairedEstimator, band_means

__all__ = ["ExposureMonitor", "SpectraMonitor"]

SIGNALS = ("pred_seat", "pred_head", "pred_force", "meas_seat", "meas_head", "meas_force")


class SpectraMonitor:
    """STH (seat -> head) and AM (seat -> force) of the predictions and of the measurements: each signal
    resampled onto one grid (:class:`~.running_spectra.GridResampler`), Welch estimates with exponential
    forgetting, published every ``period_s`` (the curve, its peak, its three bands' means)."""

    def __init__(self, rate_hz: float, f_min_hz: float, f_max_hz: float, bins: int, window_s: float,
                 forgetting_s: float, period_s: float, max_step_s: float) -> None:
        centres = log_band_grid(f_min_hz, f_max_hz, bins)
        self.period_s = period_s
        self.resamplers = {n: GridResampler(rate_hz, max_step_s=max_step_s) for n in SIGNALS}

        def est(q: str, side: str, x: str, y: str) -> PairedEstimator:
            return PairedEstimator(q, side, x, y, RunningTransferEstimator(rate_hz, centres, window_s, forgetting_s))

        self.estimators = [
            est("sth", "model", "pred_seat", "pred_head"),
            est("am", "model", "pred_seat", "pred_force"),
            est("sth", "measured", "meas_seat", "meas_head"),
            est("am", "measured", "meas_seat", "meas_force"),
        ]
        self.next_s = -math.inf

    def feed(self, name: str, t: float, v: float) -> None:
        """Resample one signal onto the spectrum grid and hand it to the estimators that use it."""
        samples = self.resamplers[name].push(t, v)
        if samples:  # once per grid step, not per input sample: the estimators' loop stays out of the hot path
            self._add(name, samples)

    def feed_block(self, name: str, t: np.ndarray, v: np.ndarray) -> None:
        # sample by sample: ~1 us each, cheaper than any vectorised form up to hundreds of samples
        push = self.resamplers[name].push
        samples = [s for ti, vi in zip(t.tolist(), v.tolist(), strict=True) for s in push(ti, vi)]
        if samples:
            self._add(name, samples)

    def _add(self, name: str, samples: list) -> None:
        for e in self.estimators:
            if name in (e.x_name, e.y_name):
                e.add(name, samples)

    def gap(self, name: str) -> None:
        """A gap in one signal: its resampling starts again."""
        self.resamplers[name].reset()

    def restart_model(self) -> None:
        """The integration restarted: the predictions' resampling and the model's estimates start again."""
        for n in ("pred_seat", "pred_head", "pred_force"):
            self.resamplers[n].reset()
        for e in self.estimators:
            if e.side == "model":
                e.restart()

    def reset(self) -> None:
        """Every signal starts over (a time jump); the long-run estimates' averages restart too, and the
        next publication comes a period after the jump."""
        self.next_s = -math.inf
        for r in self.resamplers.values():
            r.reset()
        for e in self.estimators:
            e.restart()

    def maybe_publish(self, t: float, out: list[Publication]) -> None:
        """Every ``period_s`` of stamp time (the first period after a start only arms it)."""
        if t < self.next_s:
            return
        first = self.next_s == -math.inf
        self.next_s = t + self.period_s
        if first:
            return
        for e in self.estimators:
            e.flush()
            est = e.est.estimate()
            if est is None:
                continue
            key = (e.quantity, e.side)
            out.append(Publication(T.SPECTRUM_TOPICS[key], t, "spectrum", replace(est, name=f"{e.quantity} {e.side}")))
            mag = np.nan_to_num(est.magnitude, nan=0.0)
            i = int(np.argmax(mag))
            out.append(Publication(T.SUMMARY_TOPICS[key], t, "point",
                                   (float(est.freq_hz[i]), float(mag[i]), float(est.coherence[i]))))
            ok = np.isfinite(est.magnitude) & np.isfinite(est.coherence)
            out.append(Publication(T.CURVE_TOPICS[key], t, "curve",
                                   (est.freq_hz[ok], est.magnitude[ok], est.coherence[ok])))
            bands = band_means(est.freq_hz[ok], est.magnitude[ok])
            if bands is not None:  # only when every band has a bin with a value
                out.append(Publication(T.BAND_TOPICS[key], t, "vector3", bands))

    def averages(self) -> dict[str, float]:
        return {f"{e.quantity}/{e.side}": round(e.est.n_averages, 2) for e in self.estimators}


class ExposureMonitor:
    """ISO 2631-1 running exposure of the seat, measured and predicted (:class:`~.dsp.iso2631.RunningExposure`),
    published every ``period_s``: the running 1 s r.m.s., A(8) and the VDV so far."""

    def __init__(self, daily_exposure_h: float, period_s: float) -> None:
        daily = daily_exposure_h * 3600.0 if daily_exposure_h > 0 else EIGHT_HOURS_S
        self.sides = {"measured": RunningExposure(daily_exposure_s=daily),
                      "predicted": RunningExposure(daily_exposure_s=daily)}
        self.period_s = period_s
        self.next_s = -math.inf

    def maybe_publish(self, t: float, out: list[Publication]) -> None:
        if t < self.next_s:
            return
        self.next_s = t + self.period_s
        for side, ex in self.sides.items():
            ex.flush()
            if ex.duration > 0:
                out.append(Publication(T.EXPOSURE_TOPICS[side], t, "vector3", (ex.current_rms, ex.a8, ex.vdv)))

    def restart_stream(self) -> None:
        """A time jump: the exposures carry on over it, and the next publication comes at once."""
        self.next_s = -math.inf
        for ex in self.sides.values():
            ex.restart_stream()

    def diagnostics(self) -> dict[str, Any]:
        return {side: {"level": ex.level(), "a8": ex.a8, "vdv_day": ex.vdv_day, "aw_rms": ex.aw_rms,
                       "mtvv": ex.mtvv, "duration_s": ex.duration}
                for side, ex in self.sides.items() if ex.duration > 0}
