"""The residual classes on SYNTHETIC residuals whose nature is known by construction."""

from __future__ import annotations

import numpy as np
from scipy import signal

from moto_vib_ros.analysis.diagnose.classify import classify_residual

FS = 400.0
N = int(120 * FS)


def _classify(resid: np.ndarray, road: np.ndarray, floor_psd: float, nrmse: float = 0.5):
    none = np.zeros((resid.size, 0))
    return classify_residual("road_to_seat", resid, [road], FS, nrmse, lambda f: np.full(np.shape(f), floor_psd),
                             [1e-12], none, none)


def test_white_residual_at_the_sensors_floor_is_noise():
    rng = np.random.default_rng(1)
    road, resid = rng.normal(0, 1e-3, N), rng.normal(0, 0.03, N)
    st = _classify(resid, road, 2 * 0.03**2 / FS)  # its own one-sided density
    assert st.residual_class == "noise" and 0.7 < st.floor_ratio < 1.3, st


def test_a_residual_far_above_any_floor_is_never_noise():
    """Broadband (white up to the band's 20 Hz), uncorrelated with the road, and with no more lags outside
    the 99 % bounds than the correlation test lets pass (10 %, this seed): still ~1000x what the sensors can
    leave, so an excitation the inputs lack, not noise (the correlation test alone called it noise)."""
    rng = np.random.default_rng(1)
    resid = 0.3 * signal.resample_poly(rng.normal(0, 1, N // 10), 10, 1)[:N]
    road = rng.normal(0, 1e-3, N)
    st = _classify(resid, road, 2 * 0.03**2 / FS)
    assert st.floor_ratio > 500 and st.autocorr_outside <= 0.1, st
    assert st.residual_class == "independent_excitation", st


def test_a_filtered_copy_of_the_input_is_linear_coherent():
    rng = np.random.default_rng(3)
    road = rng.normal(0, 1e-3, N)
    sos = signal.butter(2, [1.0, 12.0], btype="bandpass", fs=FS, output="sos")
    resid = 300 * signal.sosfilt(sos, road) + rng.normal(0, 0.03, N)
    st = _classify(resid, road, 2 * 0.03**2 / FS)
    assert st.residual_class == "linear_coherent" and st.linear_share > 0.8, st
