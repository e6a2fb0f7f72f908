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


def _first_order_drift(rng: np.random.Generator, n: int, std: float, corner_hz: float) -> np.ndarray:
    """A bias drift: white noise through a first-order low-pass (an exact discrete AR(1)), ``std`` overall."""
    a = np.exp(-2 * np.pi * corner_hz / FS)
    x = signal.lfilter([1.0], [1.0, -a], rng.normal(0, 1, n))
    return std * x / np.std(x)


def test_sensor_drift_is_read_below_the_band_and_under_read_in_it():
    """White floor plus a first-order drift (corner 0.2 Hz, variance 1x the white's), ten seeds: the drift's
    in-band tail read under the band is within [0.35, 1.15] of the analytic AR(1) PSD at 0.5-2 Hz in every
    seed and biased low (median 0.5-0.9: the 1/f^2 tail under-reads a corner inside the span); with it the
    residual is noise, which the white floor alone does not call it."""
    from moto_vib_ros.analysis.diagnose.classify import sensor_drift_psd

    sigma, fc = 0.03 / np.sqrt(2), 0.2
    white = 2 * sigma**2 / FS
    f = np.array([0.5, 1.0, 2.0])
    a = np.exp(-2 * np.pi * fc / FS)
    exact = 2 * sigma**2 * (1 - a**2) / (FS * np.abs(1 - a * np.exp(-2j * np.pi * f / FS)) ** 2)  # one-sided
    ratios = []
    for seed in range(20, 30):
        rng = np.random.default_rng(seed)
        resid = rng.normal(0, sigma, N) + _first_order_drift(rng, N, sigma, fc)
        drift = sensor_drift_psd(resid, FS, lambda f: np.full(np.shape(f), white))
        assert drift is not None
        ratios.append(drift(f) / exact)
        road = rng.normal(0, 1e-3, N)
        st = _classify(resid, road, white)
        assert st.residual_class == "noise" and st.drift_at_band_edge > 10, st
    r = np.array(ratios)
    assert np.all((r > 0.35) & (r < 1.15)), r
    assert 0.5 < float(np.median(r)) < 0.9, r
    rng = np.random.default_rng(20)
    resid = rng.normal(0, sigma, N) + _first_order_drift(rng, N, sigma, fc)
    fw, S = signal.welch(resid, FS, nperseg=int(8 * FS))  # the classifier's segments
    band = (fw >= 0.5) & (fw <= 20.0)
    assert float(np.mean(S[band] / white)) > 1.5  # against the white floor alone: not noise


def test_no_drift_is_read_on_a_white_residual():
    rng = np.random.default_rng(12)
    resid = rng.normal(0, 0.03, N)
    from moto_vib_ros.analysis.diagnose.classify import sensor_drift_psd

    assert sensor_drift_psd(resid, FS, lambda f: np.full(np.shape(f), 2 * 0.03**2 / FS)) is None
