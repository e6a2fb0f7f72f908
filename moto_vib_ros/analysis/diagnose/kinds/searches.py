"""Searches the directly fitted kinds share: a grid then a bounded refinement of one variable, the screening
grid's step, the band-pass's gain, and which comparisons a sensor's stream enters."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import optimize

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose.comparisons import Comparison, Path
from moto_vib_ros.analysis.diagnose.context import Context
from moto_vib_ros.analysis.diagnose.residuals import band_response

__all__ = ["SCREEN_STEP", "SENSORS", "SUB", "bandpass_gain", "grid_then_refine", "sensor_comparisons"]

# Searches over band-passed signals run on every 4th sample (100 Hz): they hold nothing above 25 Hz to alias
# (a filter's analog response is exact on any grid); the candidate found is then costed on the full grid.
SCREEN_STEP = 4
SUB = slice(None, None, SCREEN_STEP)
SENSORS = (T.IMU_SEAT, T.IMU_HEAD, T.SEAT_FORCE)  # the measured outputs' sensors


def bandpass_gain(f: float, fs: float) -> float:
    """Gain of the scorer's band-pass (forward-backward, so the squared magnitude) at ``f`` [Hz]."""
    return float(np.abs(band_response(np.array([f]), fs)[0]) ** 2)


def grid_then_refine(cost: Callable[[float], float], lo: float, hi: float, step: float,
                     screen: Callable[[float], float] | None = None) -> tuple[float, float]:
    """``(x, cost)`` at the best of a grid from ``lo`` to ``hi``, refined between its neighbours. ``screen``,
    when given, ranks the grid in ``cost``'s place (the same cost on the screening grid, :data:`SUB`); the
    refinement and the value returned are ``cost``'s."""
    grid = np.arange(lo, hi + 0.5 * step, step)
    vals = np.array([(screen or cost)(x) for x in grid])
    i = int(np.argmin(vals))
    best = float(vals[i]) if screen is None else cost(float(grid[i]))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    if b <= a:
        return float(grid[i]), best
    res = optimize.minimize_scalar(cost, bounds=(a, b), method="bounded", options={"xatol": step * 1e-2})
    return (float(res.x), float(res.fun)) if res.fun <= best else (float(grid[i]), best)


def sensor_comparisons(ctx: Context, topics: tuple[str, ...], done: set[str]
                       ) -> list[tuple[str, set[Comparison], set[Comparison]]]:
    """``(topic, compared, driven)`` of each sensor in ``topics`` the ride has and ``done`` leaves: the
    comparisons measured by it, and those whose prediction it drives (the seat IMU of the rider path)."""
    out = []
    for topic in topics:
        if topic in done or not ctx.data.has(topic):
            continue
        mm = {k for k in ctx.pred if k.topic == topic}
        mp = {k for k in ctx.pred if k.path is Path.RIDER and topic == T.IMU_SEAT}
        if mm or mp:
            out.append((topic, mm, mp))
    return out
