"""The live pipeline's comparator: each measured sample matched with the prediction at its own stamp, the
residual and the measured dynamic part published, and the running NRMSE of each output."""

from __future__ import annotations

import math
from collections import deque

from moto_vib_ros import topics as T
from moto_vib_ros.dsp.conditioning import RunningMean, RunningNrmse
from moto_vib_ros.live.publications import Publication

__all__ = ["HISTORY_S", "MATCHED_TOPICS", "MAX_PENDING", "NRMSE_RATE_HZ", "Comparator"]

NRMSE_RATE_HZ = 20.0  # running-NRMSE publications per second of stamp time
HISTORY_S = 10.0  # predictions kept for residuals of measurements that arrive late
MAX_PENDING = 50_000  # measured samples waiting for a prediction (the oldest go first, counted)
MATCHED_TOPICS = {"seat": (T.RESID_SEAT_ACCEL, T.MEAS_SEAT_ACCEL, "accel"),  # residual, measured-dynamic, kind
                  "head": (T.RESID_HEAD_ACCEL, T.MEAS_HEAD_ACCEL, "accel"),
                  "force": (T.RESID_SEAT_FORCE, T.MEAS_SEAT_FORCE, "force")}
OUTPUTS = ("seat", "head", "force")


class Comparator:
    """Predictions of the last :data:`HISTORY_S` (as the compared sensors read them) and the measured samples
    waiting for one; ``remove_mean``: the predictions' running mean is removed as the measurements' is (the
    prediction of a road-driven model is dynamic already). ``counters["unmatched_measurements"]`` counts
    every measured sample no prediction covers."""

    def __init__(self, mean_tau_s: float, nrmse_tau_s: float, remove_mean: bool, counters: dict[str, int]) -> None:
        self.history: deque = deque()  # (t, seat, head, force)
        self.pending: deque = deque()  # (stamp, output, measured dynamic value)
        self.pred_means = {k: RunningMean(mean_tau_s) for k in OUTPUTS}
        self.nrmse = {k: RunningNrmse(nrmse_tau_s) for k in OUTPUTS}
        self.remove_mean = remove_mean
        self.counters = counters
        self.next_nrmse_s = -math.inf

    def predicted(self, t: float, seat: float, head: float, force: float) -> None:
        self.history.append((t, seat, head, force))
        while self.history and self.history[0][0] < t - HISTORY_S:
            self.history.popleft()

    def predicted_many(self, rows: list[tuple[float, float, float, float]]) -> None:
        self.history.extend(rows)
        last = rows[-1][0]
        while self.history and self.history[0][0] < last - HISTORY_S:
            self.history.popleft()

    def measured(self, stamp: float, key: str, dyn: float) -> None:
        if len(self.pending) >= MAX_PENDING:
            self.pending.popleft()
            self.counters["unmatched_measurements"] += 1
        self.pending.append((stamp, key, dyn))

    def prediction_at(self, t: float) -> tuple[float, float, float] | None:
        h = self.history
        if not h or t < h[0][0] or t > h[-1][0]:
            return None
        lo, hi = 0, len(h) - 1
        while hi - lo > 1:  # bisection over the deque (random access is O(1) near the ends)
            mid = (lo + hi) // 2
            if h[mid][0] <= t:
                lo = mid
            else:
                hi = mid
        t0, *a = h[lo]
        t1, *b = h[hi]
        w = 0.0 if t1 == t0 else (t - t0) / (t1 - t0)
        return tuple(x + (y - x) * w for x, y in zip(a, b, strict=True))  # type: ignore[return-value]

    def match(self, out: list[Publication]) -> None:
        """Every waiting measurement the predictions have reached: its residual and dynamic part."""
        pend = self.pending
        while pend:
            stamp, key, dyn = pend[0]
            if not self.history or stamp > self.history[-1][0]:
                break  # the prediction has not reached this stamp yet
            pend.popleft()
            pred = self.prediction_at(stamp)
            if pred is None:
                self.counters["unmatched_measurements"] += 1
                continue
            p = {"seat": pred[0], "head": pred[1], "force": pred[2]}[key]
            p_dyn = p - self.pred_means[key].update(stamp, p) if self.remove_mean else p
            r = dyn - p_dyn
            self.nrmse[key].update(stamp, dyn, r)
            topic, measured, kind = MATCHED_TOPICS[key]
            out.append(Publication(topic, stamp, kind, r))
            out.append(Publication(measured, stamp, kind, dyn))
            if stamp >= self.next_nrmse_s:
                self.next_nrmse_s = stamp + 1.0 / NRMSE_RATE_HZ
                n = self.nrmse
                out.append(Publication(T.RESID_NRMSE, stamp, "vector3",
                                       (n["seat"].value, n["head"].value, n["force"].value)))

    def restart(self) -> None:
        """The integration restarted: no prediction from before it is matched."""
        self.history.clear()

    def reset(self) -> None:
        """A time jump: nothing from before it is matched, the predictions' means start again, and the next
        NRMSE is published at once."""
        self.next_nrmse_s = -math.inf
        self.history.clear()
        self.pending.clear()
        for m in self.pred_means.values():
            m.reset()
