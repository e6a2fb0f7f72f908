"""The block sandwich's pieces against second methods: the leave-one-block-out score against refits without
the block (exact for a linear least squares), the Satterthwaite degrees of freedom against their formula for a
regression slope, and the interval's coverage of a slope over block-correlated noise by Monte Carlo (a clock
rate is such a slope: its information sits in the end blocks)."""

from __future__ import annotations

import numpy as np
from scipy import signal, stats

from moto_vib_ros.analysis.diagnose.sandwich import block_dof, left_out_score


def _design(rng: np.random.Generator, blocks: int = 8, per_block: int = 40) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(-1.0, 1.0, blocks * per_block)
    J = np.column_stack([np.ones_like(t), t, rng.normal(size=t.size)])
    return J, np.arange(t.size) // per_block


def _block(J: np.ndarray, r: np.ndarray, sel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A block's Gram ``J_b' J_b`` and plain score ``J_b' r_b``."""
    return J[sel].T @ J[sel], J[sel].T @ r[sel]


def test_the_left_out_score_is_the_refit_without_the_block():
    rng = np.random.default_rng(3)
    J, b = _design(rng)
    y = J @ np.array([0.5, 2.0, -1.0]) + rng.normal(size=J.shape[0])
    beta = np.linalg.lstsq(J, y, rcond=None)[0]
    r = y - J @ beta
    A = J.T @ J
    bread = np.linalg.inv(A)
    for k in range(b.max() + 1):
        keep = b != k
        beta_k = np.linalg.lstsq(J[keep], y[keep], rcond=None)[0]
        np.testing.assert_allclose(bread @ left_out_score(A, bread, *_block(J, r, ~keep)), beta - beta_k,
                                   rtol=1e-9, atol=1e-12)


def test_a_block_that_alone_holds_a_parameter_keeps_its_plain_score():
    rng = np.random.default_rng(4)
    J, b = _design(rng)
    J[:, 2] = np.where(b == 0, J[:, 2], 0.0)  # the third parameter is seen in block 0 only
    r = rng.normal(size=J.shape[0])
    A = J.T @ J
    bread = np.linalg.inv(A)
    sel = b == 0
    np.testing.assert_array_equal(left_out_score(A, bread, *_block(J, r, sel)), J[sel].T @ r[sel])


def test_a_parameter_no_residual_sees_leaves_the_others_scores_as_without_it():
    rng = np.random.default_rng(7)
    J, b = _design(rng)
    r = rng.normal(size=J.shape[0])
    seen = J[:, :2]
    blind = np.column_stack([seen, np.zeros(J.shape[0])])  # a parameter the residual does not depend on
    A, A_blind = seen.T @ seen, blind.T @ blind
    score = left_out_score(A, np.linalg.inv(A), *_block(seen, r, b == 1))
    score_blind = left_out_score(A_blind, np.linalg.pinv(A_blind), *_block(blind, r, b == 1))
    np.testing.assert_allclose(score_blind[:2], score, rtol=1e-9)
    assert score_blind[2] == 0.0


def test_the_degrees_of_freedom_of_a_slope_are_satterthwaites():
    rng = np.random.default_rng(5)
    J, b = _design(rng)
    bread = np.linalg.inv(J.T @ J)
    gram = np.array([(J[b == k] @ bread).T @ (J[b == k] @ bread) for k in range(b.max() + 1)])
    dof = block_dof(gram, np.eye(3))
    # a slope's weight on sample i is ((t_i - mean t) / Sxx)^2 under equal noise, summed over its block
    t = J[:, 1]
    w = np.bincount(b, ((t - t.mean()) / np.sum((t - t.mean()) ** 2)) ** 2)
    assert abs(dof[1] - w.sum() ** 2 / np.sum(w**2)) < 0.05  # the third column is near-orthogonal, not exactly
    assert dof[1] < 0.75 * (b.max())  # the end blocks carry a slope: fewer than blocks - 1
    equal = np.ones((8, 1, 1))
    assert block_dof(equal, np.eye(1))[0] == 7.0


def test_a_slopes_interval_covers_over_block_correlated_noise():
    """2000 seeds of a line fitted to 8 blocks of noise correlated over a block's length: the leave-one-block-out
    sandwich with Satterthwaite's quantile covers 95 %; the plain sandwich with blocks - 1 does not."""
    rng = np.random.default_rng(6)
    J, b = _design(rng)
    J = J[:, :2]
    g = b.max() + 1
    A = J.T @ J
    bread = np.linalg.inv(A)
    gram = np.array([(J[b == k] @ bread).T @ (J[b == k] @ bread) for k in range(g)])
    q_slope = stats.t.ppf(0.975, block_dof(gram, np.eye(2))[1])
    q_plain = stats.t.ppf(0.975, g - 1)
    lp = signal.butter(2, 0.05, output="sos")  # noise correlated over ~20 samples, half a block
    hits = {"cr3": 0, "plain": 0}
    n = 2000
    for _ in range(n):
        e = signal.sosfilt(lp, rng.normal(size=J.shape[0] + 200))[200:]
        y = J @ np.array([0.0, 1.0]) + e
        beta = bread @ J.T @ y
        r = y - J @ beta
        s3 = np.array([left_out_score(A, bread, *_block(J, r, b == k)) for k in range(g)])
        s1 = np.array([J[b == k].T @ r[b == k] for k in range(g)])
        for name, s, q in (("cr3", s3, q_slope), ("plain", s1 * np.sqrt(g / (g - 1)), q_plain)):
            sd = np.sqrt((bread @ s.T @ s @ bread)[1, 1])
            hits[name] += abs(beta[1] - 1.0) <= q * sd
    print(f"\nSLOPE COVERAGE of {n}: {hits}")
    assert hits["cr3"] / n >= 0.93, hits
    assert hits["plain"] / n < 0.93, hits


def test_an_intervals_standard_error_is_its_half_width_over_its_own_quantile():
    from moto_vib_ros.analysis.diagnose.refinement import Intervals

    gram = np.ones((8, 2, 2))
    gram[0, 1, 1] = 20.0  # the second parameter's information sits mostly in one block: few degrees of freedom
    dof = block_dof(gram, np.eye(2))
    assert dof[0] == 7.0 and dof[1] < 3.0
    value, se = np.array([1.0, 300.0]), np.array([0.01, 5.0])
    half = stats.t.ppf(0.975, dof) * se
    iv = Intervals(("a", "b"), value, value - half, value + half, np.diag(se**2), gram)
    np.testing.assert_allclose(iv.sd(), se, rtol=1e-12)
