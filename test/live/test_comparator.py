"""The comparator alone: a measurement matched with the prediction at its own stamp (linear between the
predictions, checked against numpy.interp), and every measurement no prediction covers counted."""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.live.comparator import MAX_PENDING, Comparator


def _comparator() -> tuple[Comparator, dict[str, int]]:
    counters = {"unmatched_measurements": 0}
    return Comparator(mean_tau_s=10.0, nrmse_tau_s=10.0, remove_mean=False, counters=counters), counters


def test_a_residual_is_the_measurement_less_the_prediction_at_its_own_stamp():
    c, counters = _comparator()
    t = 100.0 + np.arange(0.0, 2.0, 1 / 400)  # predictions at 400 Hz
    seat, head, force = np.sin(7 * t), np.cos(3 * t), 600 + 5 * np.sin(2 * t)
    c.predicted_many(list(zip(t, seat, head, force, strict=True)))
    rng = np.random.default_rng(3)
    stamps = np.sort(rng.uniform(t[0], t[-1], 300))  # a sensor of its own clock, between the predictions
    measured = rng.normal(0.0, 1.0, stamps.size)
    for s, m in zip(stamps, measured, strict=True):
        c.measured(float(s), "head", float(m))
    out = []
    c.match(out)
    resid = np.array([p.value for p in out if p.topic == T.RESID_HEAD_ACCEL])
    meas = np.array([p.value for p in out if p.topic == T.MEAS_HEAD_ACCEL])
    np.testing.assert_allclose(resid, measured - np.interp(stamps, t, head), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(meas, measured)
    assert [p.stamp for p in out if p.topic == T.RESID_HEAD_ACCEL] == pytest.approx(stamps, abs=0)
    assert counters["unmatched_measurements"] == 0
    nrmse = [p for p in out if p.topic == T.RESID_NRMSE]
    assert nrmse and all(np.isfinite(p.value[1]) for p in nrmse)


def test_measurements_no_prediction_covers_are_counted_not_lost_silently():
    c, counters = _comparator()
    c.predicted_many([(10.0 + k / 100, 0.0, 0.0, 0.0) for k in range(100)])  # 10.00 to 10.99 s
    c.measured(9.5, "seat", 1.0)  # before the history: never covered
    c.measured(10.5, "seat", 1.0)
    c.measured(11.5, "seat", 1.0)  # after it: waits for the prediction to reach it
    out = []
    c.match(out)
    assert counters["unmatched_measurements"] == 1
    assert [p.stamp for p in out if p.topic == T.RESID_SEAT_ACCEL] == [10.5]
    assert len(c.pending) == 1
    for k in range(MAX_PENDING + 5):  # more waiting than the comparator holds: the oldest go, counted
        c.measured(20.0 + k * 1e-4, "force", 0.0)
    assert len(c.pending) == MAX_PENDING and counters["unmatched_measurements"] == 1 + 6
