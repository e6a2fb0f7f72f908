"""The first-order (Born) regression that screens element laws and structural changes, against
numpy.linalg.lstsq of the same weighted problem, and its one-column form against the general one."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from moto_vib_ros.analysis.diagnose.comparisons import Comparison, Path
from moto_vib_ros.analysis.diagnose.first_order import FirstOrder


def _context(rng: np.random.Generator, n: int = 4000):
    keys = [Comparison(Path.ROAD, "seat"), Comparison(Path.ROAD, "head")]
    meas = {"seat": rng.normal(0, 2.0, n), "head": rng.normal(0, 0.5, n)}
    pred = {k: meas[k.output] + rng.normal(0, 0.3, n) for k in keys}
    fit = slice(500, 3500)
    total = 1.7  # the model's cost over every comparison (also those the basis does not touch)
    ctx = SimpleNamespace(scorer=SimpleNamespace(bp=lambda x: x), meas=meas, pred=pred,
                          split=SimpleNamespace(fit=fit), fit_cost=total)
    basis = {name: {k: rng.normal(0, 1.0, n) for k in keys} for name in ("e", "v")}
    return ctx, keys, basis, fit, total


def test_coefficients_and_cost_are_the_weighted_least_squares_of_the_residual():
    ctx, keys, basis, fit, total = _context(np.random.default_rng(5))
    coef, cost = FirstOrder(ctx).of(basis)(("e", "v"))
    w = {k: 1 / np.sqrt(np.mean(ctx.meas[k.output][fit] ** 2)) for k in keys}  # 1 / rms of each measurement
    b = np.concatenate([(ctx.meas[k.output][fit] - ctx.pred[k][fit]) * w[k] for k in keys])
    A = np.column_stack([np.concatenate([basis[c][k][fit] * w[k] for k in keys]) for c in ("e", "v")])
    ref, *_ = np.linalg.lstsq(A, b, rcond=None)
    n = fit.stop - fit.start
    np.testing.assert_allclose(coef, ref, rtol=1e-10)
    # the cost drops from the model's by what the fit removes from the basis's comparisons, per sample
    assert cost == pytest.approx(total - b @ b / n + np.sum((b - A @ ref) ** 2) / n, rel=1e-12)


def test_one_column_is_the_general_regression_on_that_column():
    ctx, keys, basis, _, _ = _context(np.random.default_rng(6))
    regress = FirstOrder(ctx)
    coef, cost = regress.of(basis)(("v",))
    c1, cost1 = regress.one_column(keys)([basis["v"][k] for k in keys])
    assert c1 == pytest.approx(coef[0], rel=1e-10) and cost1 == pytest.approx(cost, rel=1e-12)
    assert regress.of(basis) is regress.of(basis)  # one regression per basis, shared by the kinds screening it
