"""Is the model's error the same all through the ride? A change-point test on the residual's block costs.

A rider who changes posture, a passenger who gets off, a tyre that is changed at a stop: the model that
fits one part of the ride does not fit the other, and a diagnosis that fits the first 60 % and judges the
rest straddles the change. Each comparison's residual is cut into BLOCK_S blocks, and each block's model
error is the residual power in the band beyond what sensor noise alone leaves there (the noise-only
residual, the same all through a ride), over the block's measured power: a constant relative error stays
constant where the road gets rougher or the ride faster, and a clean ride's is zero however its excitation
changes (the residual's own level is not: its noise share falls as the excitation rises). Those block
errors are tested for one shift in their mean:

* the statistic is the largest standardised difference of the means before and after a split (the
  CUSUM of the centred block errors), over splits that leave MIN_SIDE_BLOCKS on each side;
* its p-value is that of the same statistic over random permutations of the blocks (no distribution
  assumed), Bonferroni-corrected over the comparisons tested;
* a change is reported when p < ALPHA and the relative cost (error plus the noise share) changes by at
  least MIN_RATIO either way; its moment has a 95 % interval from a bootstrap of the blocks within each
  side.

The false-alarm rate on clean rides (no change) is measured by ``scripts/stationarity_false_alarms.py``
(docs/diagnosis.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from moto_vib_ros.analysis.diagnose.comparisons import Comparison
from moto_vib_ros.analysis.diagnose.residuals import Predictions, Scorer, head

__all__ = ["ALPHA", "BLOCK_S", "MIN_RATIO", "ChangePoint", "Stationarity", "change_point", "stationarity"]

BLOCK_S = 3.0  # the held-out judgement's blocks
ALPHA = 0.01  # family-wise false-alarm rate over the comparisons of one ride
MIN_RATIO = 2.0  # the relative cost doubles or halves: 1.25-1.72 x came of the noise estimate's error (clean rides)
MIN_SIDE_BLOCKS = 4  # a regime is at least 12 s long
PERMUTATIONS = 1999
BOOTSTRAPS = 400


@dataclass(frozen=True)
class ChangePoint:
    """One comparison's residual cost changes at ``at_s`` [s from the ride's first sample] by ``ratio``."""

    comparison: Comparison
    at_s: float
    interval_s: tuple[float, float]
    ratio: float  # cost after / cost before
    p_value: float

    def to_dict(self) -> dict[str, object]:
        return {"comparison": str(self.comparison), "at_s": round(self.at_s, 2),
                "interval_s": [round(self.interval_s[0], 2), round(self.interval_s[1], 2)],
                "cost_ratio": round(self.ratio, 4), "p_value": round(self.p_value, 5)}


@dataclass(frozen=True)
class Stationarity:
    """The test's outcome for one ride and model: what was tested and the changes found."""

    tested: tuple[Comparison, ...]
    blocks: int
    changes: tuple[ChangePoint, ...]

    @property
    def stationary(self) -> bool:
        return not self.changes

    def to_dict(self) -> dict[str, object]:
        return {"block_s": BLOCK_S, "blocks": self.blocks, "alpha": ALPHA, "min_cost_ratio": MIN_RATIO,
                "tested": [str(k) for k in self.tested], "stationary": self.stationary,
                "changes": [c.to_dict() for c in self.changes]}


def _split_statistic(y: np.ndarray) -> np.ndarray:
    """|standardised mean difference| at every split of the rows of ``y`` (..., n): the CUSUM form."""
    n = y.shape[-1]
    k = np.arange(1, n)
    s = np.cumsum(y - y.mean(axis=-1, keepdims=True), axis=-1)[..., :-1]
    stat = np.abs(s) * np.sqrt(n / (k * (n - k)))
    stat[..., : MIN_SIDE_BLOCKS - 1] = 0.0
    stat[..., n - MIN_SIDE_BLOCKS :] = 0.0
    return stat


def change_point(series: np.ndarray, n_tests: int, rng: np.random.Generator) -> tuple[int, float, float,
                                                                                      tuple[int, int]] | None:
    """``(split, p_value, shift, (lo, hi))`` of the most likely single shift in the mean of ``series`` (the
    first block after it, its permutation p-value times ``n_tests``, the mean after less the mean before, its
    95 % bootstrap interval in blocks), or None when there are too few blocks."""
    y = np.asarray(series, float)
    n = y.size
    if n < 2 * MIN_SIDE_BLOCKS:
        return None
    stat = _split_statistic(y)
    k = int(np.argmax(stat)) + 1
    perm = np.array([rng.permutation(y) for _ in range(PERMUTATIONS)])
    exceed = int(np.sum(_split_statistic(perm).max(axis=1) >= stat[k - 1]))
    p = min(1.0, (exceed + 1) / (PERMUTATIONS + 1) * n_tests)
    shift = float(y[k:].mean() - y[:k].mean())
    # where the shift is: resample each side's blocks about its own mean, find the split again
    left, right = y[:k] - y[:k].mean(), y[k:] - y[k:].mean()
    boots = np.array([np.concatenate([y[:k].mean() + rng.choice(left, k), y[k:].mean() + rng.choice(right, n - k)])
                      for _ in range(BOOTSTRAPS)])
    ks = np.argmax(_split_statistic(boots), axis=1) + 1
    lo, hi = np.percentile(ks, [2.5, 97.5])
    return k, p, shift, (math.floor(lo), math.ceil(hi))


def stationarity(meas: dict[str, np.ndarray], pred: Predictions, scorer: Scorer, start: int, fs: float,
                 t0_offset_s: float, noise_power: dict[Comparison, float] | None = None) -> Stationarity:
    """Test every comparison's residual from sample ``start`` (past the model's start from rest) to the end;
    times are reported from the ride's first sample (``t0_offset_s`` is ``start``'s time from it).
    ``noise_power``: per comparison, the band-passed residual power sensor noise alone leaves (0 if absent)."""
    rng = np.random.default_rng(20261224)  # fixed: a diagnosis is reproducible
    per = round(BLOCK_S * fs)
    errors: dict[Comparison, tuple[np.ndarray, float]] = {}
    for key, p in pred.items():
        m = scorer.bp(head(meas[key.output], p.size))[start:]
        r = m - scorer.bp(p)[start:]
        n = r.size // per
        if n < 2 * MIN_SIDE_BLOCKS:
            continue
        rb = np.mean(r[: n * per].reshape(n, per) ** 2, axis=1)
        mb = np.maximum(np.mean(m[: n * per].reshape(n, per) ** 2, axis=1), 1e-300)
        noise = (noise_power or {}).get(key, 0.0)
        errors[key] = ((rb - noise) / mb, noise / float(np.mean(mb)))
    changes = []
    for key, (y, noise_share) in errors.items():
        found = change_point(y, len(errors), rng)
        if found is None:
            continue
        k, pv, _, (lo, hi) = found
        before, after = (max(float(np.mean(part)) + noise_share, 1e-12) for part in (y[:k], y[k:]))
        ratio = after / before
        if pv < ALPHA and max(ratio, 1 / ratio) >= MIN_RATIO:
            # a moment inside a block mixes it: the interval reaches one block further either way
            changes.append(ChangePoint(key, t0_offset_s + k * BLOCK_S, (t0_offset_s + (lo - 1) * BLOCK_S,
                                                                         t0_offset_s + (hi + 1) * BLOCK_S), ratio, pv))
    blocks = max((y.size for y, _ in errors.values()), default=0)
    return Stationarity(tuple(errors), blocks, tuple(changes))
