"""A stream's spline built over the samples a query reaches gives the values of the spline over all of them
(scipy's CubicSpline, not-a-knot), inside the samples and past their ends."""

from __future__ import annotations

import numpy as np
from scipy import interpolate

from moto_vib_ros.analysis.alignment import SPLINE_KEPT_KNOTS, LocalSpline


def test_a_local_spline_is_the_whole_streams_spline_wherever_it_is_asked():
    rng = np.random.default_rng(8)
    n = SPLINE_KEPT_KNOTS + 50_000  # longer than a kept piece: a query of all of it builds one it does not keep
    t = 1.75e9 + np.cumsum(rng.uniform(0.0024, 0.0026, n))  # a 400 Hz clock with jitter
    v = np.cumsum(rng.normal(size=n)) * 1e-3
    whole = interpolate.CubicSpline(t, v, extrapolate=True)
    local = LocalSpline(t, v)
    scale = float(np.max(np.abs(v)))
    for a, b in ((1000, 1200), (5, 80), (n - 90, n - 1), (0, n - 1), (200_000, 200_010)):
        x = np.linspace(t[a], t[b], 3 * (b - a) + 1) + 0.0007  # between samples
        np.testing.assert_allclose(local(x), whole(x), rtol=0, atol=1e-10 * scale)
    past = np.array([t[0] - 0.01, t[-1] + 0.01])  # a stamp correction reaches past the ends
    np.testing.assert_allclose(local(past), whole(past), rtol=0, atol=1e-10 * scale)
