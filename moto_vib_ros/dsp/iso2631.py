"""Whole-body vibration per ISO 2631-1:1997 (Annex A weightings, clause 6 evaluation) and the daily
exposure limits of EU Directive 2002/44/EC.

Weightings are products of four sections (ISO 2631-1 Annex A.2), ``p = j 2 pi f``:

* band limiting high-pass ``H_h = p^2 / (p^2 + w1 p / Q1 + w1^2)`` and low-pass
  ``H_l = w2^2 / (p^2 + w2 p / Q1 + w2^2)``, f1 = 0.4 Hz, f2 = 100 Hz, Q1 = 1/sqrt(2);
* acceleration-velocity transition ``H_t = (1 + p/w3) / (1 + p/(Q4 w4) + p^2/w4^2)``;
* upward step ``H_s = (1 + p/(Q5 w5) + p^2/w5^2) / (1 + p/(Q6 w6) + p^2/w6^2) * (w5/w6)^2``.

Wk (vertical, seat): f3 = f4 = 12.5 Hz, Q4 = 0.63, f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91.
Wd (horizontal): f3 = f4 = 2 Hz, Q4 = 0.63, no step.

The digital filter maps each section separately by the bilinear transform, prewarped at the
section's own corner frequency, and runs as second-order sections (an 8th-order b, a polynomial loses
the 0.4 Hz high-pass to round-off at kHz rates).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import signal

from moto_vib_ros.errors import MotoVibError

# EU Directive 2002/44/EC, whole-body vibration, A(8) [m/s^2] and VDV [m/s^1.75].
ACTION_A8 = 0.5
LIMIT_A8 = 1.15
ACTION_VDV = 9.1
LIMIT_VDV = 21.0
EIGHT_HOURS_S = 8 * 3600.0
# ISO 2631-1:1997 Annex C.2.3: likely reactions to the overall weighted r.m.s. a_w [m/s^2] (public
# transport); the bands overlap, as the standard prints them.
COMFORT_REACTIONS = ((0.0, 0.315, "not uncomfortable"), (0.315, 0.63, "a little uncomfortable"),
                     (0.5, 1.0, "fairly uncomfortable"), (0.8, 1.6, "uncomfortable"), (1.25, 2.5, "very uncomfortable"),
                     (2.0, float("inf"), "extremely uncomfortable"))
# ISO 2631-1:1997 Annex B.3.1 (Figure B.1, eq. B.1): health guidance caution zone for 8 h, in A(8) terms.
HEALTH_CAUTION_A8 = (0.45, 0.9)


@dataclass(frozen=True)
class Weighting:
    """Parameters of one ISO 2631-1 frequency weighting (Annex A, Table A.2)."""

    name: str
    f3: float
    f4: float
    q4: float
    f5: float | None = None
    q5: float | None = None
    f6: float | None = None
    q6: float | None = None
    f1: float = 0.4
    f2: float = 100.0
    q1: float = 1 / math.sqrt(2)


WK = Weighting("Wk", f3=12.5, f4=12.5, q4=0.63, f5=2.37, q5=0.91, f6=3.35, q6=0.91)
WD = Weighting("Wd", f3=2.0, f4=2.0, q4=0.63)
WEIGHTINGS = {"Wk": WK, "Wd": WD}


def _sections(w: Weighting) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Analog sections as (b, a, prewarp frequency [Hz]) in powers of s, highest first."""
    w1, w2, w3, w4 = (2 * math.pi * f for f in (w.f1, w.f2, w.f3, w.f4))
    out = [
        (np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / w.q1, w1 * w1]), w.f1),
        (np.array([0.0, 0.0, w2 * w2]), np.array([1.0, w2 / w.q1, w2 * w2]), w.f2),
        (np.array([0.0, 1.0 / w3, 1.0]), np.array([1.0 / w4**2, 1.0 / (w.q4 * w4), 1.0]), w.f4),
    ]
    if w.f5 is not None and w.f6 is not None and w.q5 is not None and w.q6 is not None:
        w5, w6 = 2 * math.pi * w.f5, 2 * math.pi * w.f6
        k = (w5 / w6) ** 2
        out.append((k * np.array([1.0 / w5**2, 1.0 / (w.q5 * w5), 1.0]),
                    np.array([1.0 / w6**2, 1.0 / (w.q6 * w6), 1.0]), math.sqrt(w.f5 * w.f6)))
    return out


def weighting_response(freq_hz: np.ndarray | float, weighting: Weighting | str = WK) -> np.ndarray:
    """Complex analytic response of the weighting at ``freq_hz``."""
    w = WEIGHTINGS[weighting] if isinstance(weighting, str) else weighting
    s = 1j * 2 * np.pi * np.asarray(freq_hz, dtype=float)
    h = np.ones_like(s)
    for b, a, _ in _sections(w):
        h = h * np.polyval(b, s) / np.polyval(a, s)
    return h


def weighting_sos(fs: float, weighting: Weighting | str = WK) -> np.ndarray:
    """Digital weighting filter at sample rate ``fs`` [Hz] as second-order sections.

    Each section is prewarped at its own corner (at most 0.45 fs); the 100 Hz band-limiting low-pass
    at fs/10 (0.8 fs/10 above 1 kHz) and the transition at 0.5 fs/10 when that is far above its
    corner. Measured deviation from the analytic response, 0.5 Hz to fs/10: <= 0.44 dB for 100 Hz to
    20 kHz (:func:`sos_deviation_db` reports it; the tests check it).
    """
    w = WEIGHTINGS[weighting] if isinstance(weighting, str) else weighting
    if fs <= 0:
        raise MotoVibError(f"fs: expected a sample rate > 0 Hz, got {fs}")
    rows = []
    for i, (b, a, f_warp) in enumerate(_sections(w)):
        fw = min(f_warp, 0.45 * fs)
        if i == 1:  # the band-limiting low-pass: exact at the top of the usable band (fs/10), or near it
            fw = fs / 10 if fs / 10 <= w.f2 else 0.8 * fs / 10
        elif i == 2 and fs / 10 > 4 * fw:  # the transition's 1/f slope, where fs/10 is far above it
            fw = max(fw, 0.5 * fs / 10)
        bz, az = _bilinear_prewarped(b, a, fs, fw)
        bz = np.concatenate([np.zeros(3 - bz.size), bz]) if bz.size < 3 else bz
        az = np.concatenate([np.zeros(3 - az.size), az]) if az.size < 3 else az
        rows.append(np.concatenate([bz / az[0], az / az[0]]))
    return np.array(rows)


def _bilinear_prewarped(b: np.ndarray, a: np.ndarray, fs: float, f_warp: float) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear transform with the response exact at ``f_warp`` (s -> k (z-1)/(z+1), k = w/tan(w/2fs))."""
    wc = 2 * math.pi * f_warp
    k = wc / math.tan(wc / (2 * fs))
    return signal.bilinear(b, a, fs=k / 2)


def sos_deviation_db(fs: float, weighting: Weighting | str = WK, f_max: float | None = None,
                     n: int = 400) -> float:
    """Largest |digital| / |analytic| deviation [dB] from 0.5 Hz to ``f_max`` (default fs/10)."""
    f = np.geomspace(0.5, f_max or fs / 10, n)
    _, hd = signal.sosfreqz(weighting_sos(fs, weighting), worN=f, fs=fs)
    return float(np.max(np.abs(20 * np.log10(np.abs(hd) / np.abs(weighting_response(f, weighting))))))


# --------------------------------------------------------------------------------------------------
# Evaluation (ISO 2631-1 clause 6)


@dataclass(frozen=True)
class ExposureSummary:
    """Clause 6 quantities of a weighted acceleration record, SI units."""

    duration_s: float
    aw_rms: float  # weighted r.m.s., eq. (1)
    mtvv: float  # maximum transient vibration value, 1 s running r.m.s., eq. (3)
    vdv: float  # fourth-power vibration dose value, eq. (5) [m/s^1.75]
    peak: float
    crest_factor: float  # peak / a_w (clause 6.2.1: > 9 calls for the additional methods)
    mtvv_ratio: float  # MTVV / a_w (eq. 6: > 1.5 calls for the additional methods)
    vdv_ratio: float  # VDV / (a_w T^1/4) (eq. 7: > 1.75 calls for the additional methods)
    a8: float  # daily exposure A(8) = a_w sqrt(T_day / 8 h), Directive 2002/44/EC
    vdv_day: float  # VDV over the daily exposure time, scaled by (T_day / T)^1/4
    time_to_action_a8_s: float
    time_to_limit_a8_s: float
    time_to_action_vdv_s: float
    time_to_limit_vdv_s: float

    @property
    def additional_methods_needed(self) -> bool:
        return self.crest_factor > 9 or self.mtvv_ratio > 1.5 or self.vdv_ratio > 1.75

    def as_dict(self) -> dict[str, float | bool]:
        d: dict[str, float | bool] = {k: float(getattr(self, k)) for k in self.__dataclass_fields__}
        d["additional_methods_needed"] = self.additional_methods_needed
        return d


def running_rms(t: np.ndarray, aw: np.ndarray, tau: float = 1.0) -> np.ndarray:
    """Linear-integration running r.m.s. over the last ``tau`` seconds (eq. 2), at every sample."""
    dt = np.diff(t, prepend=t[0] - (t[1] - t[0] if t.size > 1 else 1.0))
    e = np.cumsum(aw * aw * dt)
    start = np.searchsorted(t, t - tau, side="right")
    window = e - np.concatenate([[0.0], e])[start]
    span = np.minimum(t - t[0] + dt[0], tau)
    return np.sqrt(np.maximum(window, 0.0) / np.maximum(span, 1e-12))


def summarise(t: np.ndarray, aw: np.ndarray, daily_exposure_s: float = EIGHT_HOURS_S, tau: float = 1.0
              ) -> ExposureSummary:
    """Clause 6 quantities and the Directive's daily values of the weighted acceleration ``aw``."""
    t = np.asarray(t, dtype=float)
    aw = np.asarray(aw, dtype=float)
    if t.size < 2:
        raise MotoVibError("summarise: expected at least 2 samples")
    dt = np.diff(t, prepend=t[0] - (t[1] - t[0]))
    T = float(np.sum(dt))
    rms = math.sqrt(float(np.sum(aw * aw * dt)) / T)
    vdv = float(np.sum(aw**4 * dt)) ** 0.25
    mtvv = float(np.max(running_rms(t, aw, tau)[t - t[0] >= tau - 1e-9])) if T >= tau else rms
    peak = float(np.max(np.abs(aw)))
    return _summary(T, rms, vdv, mtvv, peak, daily_exposure_s)


def combine_periods(parts: list[ExposureSummary], daily_exposure_s: float = EIGHT_HOURS_S) -> ExposureSummary:
    """The exposure of several periods analysed each on its own (ISO 2631-1 Annex B.3.1: the energy-
    equivalent a_w = [sum a_wi^2 T_i / sum T_i]^1/2; VDV by its fourth power, [sum VDV_i^4]^1/4, clause
    6.3.2; MTVV and peak are the largest of the periods')."""
    if not parts:
        raise MotoVibError("combine_periods: expected at least one period")
    T = sum(p.duration_s for p in parts)
    rms = math.sqrt(sum(p.aw_rms**2 * p.duration_s for p in parts) / T)
    vdv = sum(p.vdv**4 for p in parts) ** 0.25
    return _summary(T, rms, vdv, max(p.mtvv for p in parts), max(p.peak for p in parts), daily_exposure_s)


def _summary(T: float, rms: float, vdv: float, mtvv: float, peak: float, daily_exposure_s: float) -> ExposureSummary:
    vdv_day = vdv * (daily_exposure_s / T) ** 0.25
    return ExposureSummary(
        duration_s=T, aw_rms=rms, mtvv=mtvv, vdv=vdv, peak=peak,
        crest_factor=peak / rms if rms > 0 else 0.0,
        mtvv_ratio=mtvv / rms if rms > 0 else 0.0,
        vdv_ratio=vdv / (rms * T**0.25) if rms > 0 else 0.0,
        a8=rms * math.sqrt(daily_exposure_s / EIGHT_HOURS_S), vdv_day=vdv_day,
        time_to_action_a8_s=_time_to(ACTION_A8 / rms, 2) if rms > 0 else math.inf,
        time_to_limit_a8_s=_time_to(LIMIT_A8 / rms, 2) if rms > 0 else math.inf,
        time_to_action_vdv_s=T * (ACTION_VDV / vdv) ** 4 if vdv > 0 else math.inf,
        time_to_limit_vdv_s=T * (LIMIT_VDV / vdv) ** 4 if vdv > 0 else math.inf,
    )


def comfort_reactions(aw: float) -> list[str]:
    """ISO 2631-1 Annex C likely comfort reactions to a weighted r.m.s. ``aw`` [m/s^2] (one or two, the
    bands overlap)."""
    return [label for lo, hi, label in COMFORT_REACTIONS if lo <= aw < hi]


def health_guidance_zone(a8: float) -> str:
    """Where a daily exposure A(8) [m/s^2] falls against ISO 2631-1 Annex B's health guidance caution zone:
    'below' (health effects not clearly documented), 'within' (caution), 'above' (health risks likely)."""
    lo, hi = HEALTH_CAUTION_A8
    return "below" if a8 < lo else "within" if a8 <= hi else "above"


def _time_to(ratio: float, power: int) -> float:
    """Exposure time at which A(8) reaches a value: T = 8 h (value / a_w)^2."""
    return EIGHT_HOURS_S * ratio**power


def weighted_acceleration(t: np.ndarray, a: np.ndarray, weighting: Weighting | str = WK) -> tuple[np.ndarray, float]:
    """Weighted acceleration of a uniformly sampled record; returns (a_w(t), fs)."""
    t = np.asarray(t, dtype=float)
    fs = 1.0 / float(np.median(np.diff(t)))
    return signal.sosfilt(weighting_sos(fs, weighting), np.asarray(a, dtype=float)), fs


FLUSH_BATCH = 256  # samples filtered per sosfilt call (~50 us each, whatever the length)


class RunningExposure:
    """Live ISO 2631-1 exposure of one acceleration stream (dynamic part, gravity removed).

    The sample rate is estimated from the first ``n_rate`` stamps; those samples are kept and
    filtered once the filter exists, so the result equals :func:`weighted_acceleration` +
    :func:`summarise` on the same record.
    """

    def __init__(self, weighting: Weighting | str = WK, tau: float = 1.0, n_rate: int = 64,
                 daily_exposure_s: float = EIGHT_HOURS_S) -> None:
        self.weighting = weighting
        self.tau = tau
        self.n_rate = n_rate
        self.daily = daily_exposure_s
        self.reset()

    def reset(self) -> None:
        self._pending_t: list[float] = []
        self._pending_a: list[float] = []
        self._sos: np.ndarray | None = None
        self._zi: np.ndarray | None = None
        self._t_last: float | None = None
        self._dt0 = 0.0
        self.energy = 0.0  # integral of a_w^2 dt
        self.dose4 = 0.0  # integral of a_w^4 dt
        self.duration = 0.0
        self.peak = 0.0
        self.mtvv = 0.0
        self._window_t = np.zeros(0)  # stamps and a_w^2 dt of the last tau
        self._window_e = np.zeros(0)
        self.current_rms = 0.0  # running 1 s r.m.s.

    def restart_stream(self) -> None:
        """After a time jump (looped replay): keep the dose so far, restart the filter."""
        self.flush()
        self._t_last = None
        if self._zi is not None:
            self._zi = np.zeros_like(self._zi)
        self._window_t, self._window_e = np.zeros(0), np.zeros(0)

    def push(self, t: float, a: float) -> None:
        self._pending_t.append(t)
        self._pending_a.append(a)
        self._after_push()

    def push_many(self, t: Sequence[float], a: Sequence[float]) -> None:
        """:meth:`push` for many samples: the same result, one list extension."""
        self._pending_t.extend(t)
        self._pending_a.extend(a)
        self._after_push()

    def _after_push(self) -> None:
        if self._sos is None and len(self._pending_t) >= self.n_rate:
            fs = 1.0 / float(np.median(np.diff(self._pending_t[: self.n_rate])))
            self._sos = weighting_sos(fs, self.weighting)
            self._zi = np.zeros((self._sos.shape[0], 2))
            self._dt0 = 1.0 / fs
        if self._sos is not None and len(self._pending_t) >= FLUSH_BATCH:
            self.flush()

    def flush(self) -> None:
        """Filter the pending samples and add them to the dose and the running 1 s r.m.s. (vectorised)."""
        if self._sos is None or not self._pending_t:
            return
        aw, self._zi = signal.sosfilt(self._sos, np.asarray(self._pending_a), zi=self._zi)
        t = np.asarray(self._pending_t)
        self._pending_t.clear()
        self._pending_a.clear()
        dt = np.diff(t, prepend=math.nan if self._t_last is None else self._t_last)
        dt[~((dt > 0) & (dt <= 10 * self._dt0))] = self._dt0  # a gap or a time jump: one nominal step
        self._t_last = float(t[-1])
        e = aw * aw * dt
        self.energy += float(e.sum())
        self.dose4 += float((e * aw * aw).sum())
        duration = self.duration + np.cumsum(dt)
        self.duration = float(duration[-1])
        self.peak = max(self.peak, float(np.abs(aw).max()))
        # Running r.m.s. over (t - tau, t]: differences of one cumulative sum over the kept window + batch.
        all_t = np.concatenate([self._window_t, t])
        all_e = np.concatenate([self._window_e, e])
        cum = np.concatenate([[0.0], np.cumsum(all_e)])
        first = np.searchsorted(all_t, t - self.tau, side="right")
        in_window = cum[self._window_t.size + 1 + np.arange(t.size)] - cum[first]
        span = np.minimum(duration, self.tau)
        rms = np.sqrt(np.maximum(in_window, 0.0) / np.where(span > 0, span, 1.0)) * (span > 0)
        self.current_rms = float(rms[-1])
        full = duration >= self.tau - 1e-9
        if full.any():
            self.mtvv = max(self.mtvv, float(rms[full].max()))
        self._window_t, self._window_e = all_t[first[-1]:], all_e[first[-1]:]

    @property
    def aw_rms(self) -> float:
        return math.sqrt(self.energy / self.duration) if self.duration > 0 else 0.0

    @property
    def vdv(self) -> float:
        return self.dose4**0.25

    @property
    def a8(self) -> float:
        return self.aw_rms * math.sqrt(self.daily / EIGHT_HOURS_S)

    @property
    def vdv_day(self) -> float:
        return self.vdv * (self.daily / self.duration) ** 0.25 if self.duration > 0 else 0.0

    def level(self) -> int:
        """0 OK, 1 at or above the action value, 2 at or above the limit value (A(8) or VDV)."""
        if self.a8 >= LIMIT_A8 or self.vdv_day >= LIMIT_VDV:
            return 2
        if self.a8 >= ACTION_A8 or self.vdv_day >= ACTION_VDV:
            return 1
        return 0
