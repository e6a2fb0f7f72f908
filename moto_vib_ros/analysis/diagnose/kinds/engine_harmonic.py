"""An engine harmonic as the diagnosis sees it: a sinusoidal force at a motorcycle node, at the residual's
narrowband peaks, its amplitude and phase a linear least squares per frequency; fitted as a frequency step,
a force and the phase at the fit's start (the phase at stamp 0 moves by 2 pi df t ~ 1e10 df)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from scipy import optimize

from moto_vib_ros.analysis.diagnose.comparisons import Path
from moto_vib_ros.analysis.diagnose.context import Context, Fit
from moto_vib_ros.analysis.diagnose.kinds.base import Kind
from moto_vib_ros.analysis.diagnose.kinds.searches import bandpass_gain
from moto_vib_ros.analysis.diagnose.residuals import output_names
from moto_vib_ros.dynamics.statespace import mode_state_space, rider_chain
from moto_vib_ros.model.effects import Effect, EngineHarmonic
from moto_vib_ros.model.realisation import equivalent_linear_model

if TYPE_CHECKING:
    from moto_vib_ros.analysis.diagnose.stages import Proposal

MAX_HARMONIC_PEAKS = 3  # the strongest narrowband peaks tried as engine harmonics


def fit_engine_harmonics(ctx: Context, peaks_hz: list[float]) -> list[Fit]:
    """Sinusoidal forces at motorcycle nodes, at the residual's narrowband peaks (road path)."""
    d = ctx.data
    if not d.has_road or not peaks_hz:
        return []
    lin = equivalent_linear_model(ctx.model)
    rider = set(rider_chain(lin)) | {lin.seat}
    keys = [k for k in ctx.pred if k.path is Path.ROAD]
    names = output_names(lin)
    span = ctx.split.fit  # 60 s at most: a frequency to 1e-3 Hz needs no more, and the grid search scans it
    tt = d.t[span]
    resid = np.array([ctx.scorer.bp(ctx.meas[k.output] - ctx.pred[k])[span] for k in keys])
    w2 = np.array([1.0 / np.mean(ctx.scorer.bp(ctx.meas[k.output])[span] ** 2) for k in keys])
    tau = tt - tt[0]
    bb = float(w2 @ np.sum(resid**2, axis=1))
    fits: list[tuple[EngineHarmonic, Fit]] = []
    for node in (n for n in lin.node_names if n not in rider):
        vec = np.zeros(len(lin.nodes))
        vec[lin.node_index(node)] = 1.0
        ss = mode_state_space(lin, "road", [("h", vec)]).select_outputs([names[k.output] for k in keys])
        if np.max(np.abs(ss.frequency_response(np.array([5.0]))[0, :, -1])) < 1e-9:
            continue  # no path from this node to the outputs

        def solve(f: float, ss=ss) -> tuple[float, complex]:
            # outputs per newton, times the zero-phase band-pass gain the residual went through
            H = ss.frequency_response(np.array([f]))[0, :, -1] * bandpass_gain(f, d.fs)
            return _sinusoid_fit(H, f, tau, resid, w2, bb)

        for f0 in peaks_hz[:MAX_HARMONIC_PEAKS]:
            fine = np.arange(f0 - 0.25, f0 + 0.25, 0.1 / (tt[-1] - tt[0]))
            costs = [solve(f)[0] for f in fine]
            i = int(np.argmin(costs))
            res = optimize.minimize_scalar(lambda f: solve(f)[0], bounds=(fine[max(i - 1, 0)],
                                           fine[min(i + 1, fine.size - 1)]), method="bounded",
                                           options={"xatol": 1e-6})
            f = float(res.x)
            _, a = solve(f)
            # F sin(w t + phi) = Re(-j F e^{j phi} e^{j w t}); the fit's phase is referred to tt[0]
            amp = complex(1j * a)
            phase = float(np.angle(amp) - 2 * np.pi * f * tt[0])
            # full precision: the phase refers to stamp time 0, so freq_hz * t is ~1e11 rad
            eff = EngineHarmonic(node, f, float(abs(amp)), float(np.mod(phase, 2 * np.pi)))
            fits.append((eff, Fit(eff, ctx.cost_of(ctx.model.with_effects(eff)))))
    # The engine hangs in the frame: prefer the chassis when another node fits no better than 2 %.
    best: dict[float, tuple[EngineHarmonic, Fit]] = {}
    for eff, fit in fits:
        key = round(eff.freq_hz, 1)
        cur = best.get(key)
        if cur is None or fit.cost_fit < cur[1].cost_fit * (0.98 if cur[0].node == "chassis" else 1.0) or (
                eff.node == "chassis" and fit.cost_fit < cur[1].cost_fit * 1.02):
            best[key] = (eff, fit)
    return [fit for _, fit in best.values()]


def _sinusoid_fit(H: np.ndarray, f: float, tau: np.ndarray, resid: np.ndarray, w2: np.ndarray, bb: float
                  ) -> tuple[float, complex]:
    """``(cost, a)`` of the weighted least squares ``resid_k(tau) ~ Re(H_k a e^{j 2 pi f tau})`` over comparisons k
    (weights ``w2`` on the squares, ``bb`` the weighted ``sum resid^2``), from its 2 x 2 normal equations: the
    sums of ``resid_k e^{j w tau}`` and of ``e^{2 j w tau}`` instead of a matrix of 2 columns per sample."""
    e = np.exp(2j * np.pi * f * tau)
    z = resid @ e  # sum r_k cos + j sum r_k sin
    e2 = e @ e
    cc, sn, cs = (tau.size + e2.real) / 2, (tau.size - e2.real) / 2, e2.imag / 2
    hr, hi, c, s = H.real, H.imag, z.real, z.imag
    ab = np.array([w2 @ (hr * c - hi * s), -(w2 @ (hr * s + hi * c))])
    a11 = w2 @ (hr**2 * cc - 2 * hr * hi * cs + hi**2 * sn)
    a22 = w2 @ (hr**2 * sn + 2 * hr * hi * cs + hi**2 * cc)
    a12 = -(w2 @ ((hr**2 - hi**2) * cs + hr * hi * (cc - sn)))
    coef, *_ = np.linalg.lstsq(np.array([[a11, a12], [a12, a22]]), ab, rcond=None)
    return max(bb - float(coef @ ab), 0.0), complex(coef[0], coef[1])


def _propose(p: Proposal) -> list[Fit]:
    road = p.characterisation.stats.get("road_to_seat")
    if road is None or not road.peaks_hz:
        return []
    p.progress("engine harmonics")
    return fit_engine_harmonics(p.ctx, road.peaks_hz)


FREQ_STEP_HZ = 1e-2  # the fit-space unit of frequency


def _fit_space(effect: Effect, t_ref: float) -> tuple[np.ndarray, Callable[[np.ndarray], Effect]]:
    # (frequency change, force, phase at t_ref): the phase at stamp 0 moves by 2 pi df t_ref ~ 1e10 df
    assert isinstance(effect, EngineHarmonic)
    f0, scale = effect.freq_hz, max(effect.force_n, 1.0)
    z0 = np.array([0.0, effect.force_n / scale, effect.phase_rad + 2 * math.pi * f0 * t_ref])

    def build(z: np.ndarray) -> Effect:
        f = f0 + float(z[0]) * FREQ_STEP_HZ
        phase = float(np.mod(float(z[2]) - 2 * math.pi * f * t_ref, 2 * math.pi))
        return replace(effect, freq_hz=f, force_n=max(float(z[1]) * scale, 0.0), phase_rad=phase)

    return z0, build


def _phase_per_freq(effect: Effect, t_ref: float) -> float:
    return -2 * math.pi * t_ref


KIND = Kind(EngineHarmonic, "excitation", propose=_propose, fit_space=_fit_space, phase_per_freq=_phase_per_freq)
