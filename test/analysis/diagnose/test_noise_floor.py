"""A stream's white noise floor (``AlignedRide.noise_density``) against its analytic value, for uniform
stamps, stamps that jitter about the true sample times, and irregular stamps that are right (SYNTHETIC
streams: a 6 Hz sine and a 31 Hz one, white noise).

A sample taken at t_k but stamped t_k + j_k is misplaced by -x'(t_k) j_k: white, of one-sided density
2 sigma_j^2 E[x'^2] / fs on top of the sensor's 2 sigma_n^2 / fs. The raw samples do not show it (they
were taken on a uniform clock); it is what the analysis, which places samples by their stamps, sees. Read
on the raw samples, a clean class D ride with 0.3 ms jitter had residuals 1.6-3.9 x 'what noise leaves'
and was called `unexplained`."""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros.analysis.alignment import AlignedRide
from moto_vib_ros.recording.dataset import Ride, Stream

FS, N = 300.0, 30000
SIGMA_N = 0.03  # m/s^2, a realistic accelerometer noise


def _signal(t: np.ndarray) -> np.ndarray:
    return 0.8 * np.sin(2 * np.pi * 6.0 * t) + 0.3 * np.sin(2 * np.pi * 31.0 * t + 1.0)


def _rms_derivative_sq() -> float:
    return (0.8 * 2 * np.pi * 6.0) ** 2 / 2 + (0.3 * 2 * np.pi * 31.0) ** 2 / 2


def _floor(stamps: np.ndarray, values: np.ndarray) -> float:
    ride = Ride("synthetic", {"/imu/seat": Stream("/imu/seat", "sensor_msgs/msg/Imu", stamps, values)})
    floor = AlignedRide(ride, 400.0, ["/imu/seat"]).noise_density("/imu/seat")
    assert floor is not None
    return floor


@pytest.mark.parametrize("jitter_s", [0.0, 1e-4, 3e-4])
def test_the_floor_of_jittered_stamps_includes_the_misplacement(jitter_s):
    rng = np.random.default_rng(7)
    t_true = 1.75e9 + np.arange(N) / FS  # stamps since the epoch, as a logger writes them
    values = _signal(t_true - 1.75e9) + rng.normal(0, SIGMA_N, N)
    stamps = t_true + rng.normal(0, jitter_s, N) if jitter_s else t_true
    expected = 2 * (SIGMA_N**2 + jitter_s**2 * _rms_derivative_sq()) / FS
    assert _floor(stamps, values) == pytest.approx(expected, rel=0.15)


def test_irregular_stamps_that_are_right_add_nothing():
    """Samples really taken at irregular times (the stamps say when): the floor is the sensor's alone;
    read as if uniform, the same samples would show 1.8 x that."""
    rng = np.random.default_rng(8)
    stamps = 1.75e9 + np.cumsum(rng.uniform(0.5, 1.5, N)) / FS
    values = _signal(stamps - 1.75e9) + rng.normal(0, SIGMA_N, N)
    assert _floor(stamps, values) == pytest.approx(2 * SIGMA_N**2 / FS, rel=0.15)
