"""The test plants' sum of lines against the sum written out term by term (the second method)."""

from __future__ import annotations

import numpy as np
import pytest

from support.plants import CHUNK, MultiSine, sum_of_lines, uniform_step


def _direct(t, w, coef):
    return np.exp(1j * np.multiply.outer(t, w)) @ coef


@pytest.mark.parametrize("n", [4 * CHUNK, 4 * CHUNK + 517, 60_000])
def test_a_uniform_grid_of_any_length_equals_the_term_by_term_sum(n):
    rng = np.random.default_rng(n)
    w = 2 * np.pi * rng.uniform(0.3, 25.0, 90)
    coef = rng.normal(size=(90, 3)) + 1j * rng.normal(size=(90, 3))
    t = 1.7e3 + np.arange(n) / 2000.0  # an epoch-like start: the chunk phasors carry it
    assert uniform_step(t) == pytest.approx(1 / 2000.0, rel=1e-9)
    got, want = sum_of_lines(t, w, coef), _direct(t, w, coef)
    assert got.shape == (n, 3)
    scale = np.abs(coef).sum(axis=0)
    assert np.max(np.abs(got - want) / scale) < 1e-11  # the exponentials' own round-off at ~3e4 rad
    one = sum_of_lines(t, w, coef[:, 0])
    assert one.shape == (n,) and np.max(np.abs(one - want[:, 0])) < 1e-11 * scale[0]


def test_an_irregular_grid_and_a_scalar_take_the_direct_sum():
    rng = np.random.default_rng(3)
    road = MultiSine.random(rng)
    t = np.sort(rng.uniform(0.0, 30.0, 5 * CHUNK))
    assert uniform_step(t) is None
    want = np.sin(2 * np.pi * np.multiply.outer(t, road.freqs) + road.phases) @ road.amps
    assert np.array_equal(road(t), want)
    assert road(1.25) == pytest.approx(float(np.sin(2 * np.pi * road.freqs * 1.25 + road.phases) @ road.amps),
                                       abs=1e-15)
    uniform = np.arange(0.0, 30.0, 1 / 400.0)
    assert np.max(np.abs(road(uniform) - np.sin(2 * np.pi * np.multiply.outer(uniform, road.freqs)
                                                   + road.phases) @ road.amps)) < 1e-14
