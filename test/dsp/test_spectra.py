"""The offline H1 estimate's Welch spectra, taken a piece of segments at a time, against scipy's over the
whole record, and the estimate against a known transfer function."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from moto_vib_ros.dsp import spectra
from moto_vib_ros.dsp.spectra import h1_estimate, welch_spectra


@pytest.mark.parametrize("n", [400 * 60 + 7, 400 * 8, 3201])  # many pieces and a remainder; one segment
def test_piecewise_welch_spectra_are_scipys_over_the_whole_record(n, monkeypatch):
    monkeypatch.setattr(spectra, "SEGMENTS_PER_PIECE", 5)  # 60 s of 8 s segments: four pieces, one short
    rng = np.random.default_rng(4)
    x = rng.normal(size=n)
    y = signal.lfilter([0.3, 0.2], [1.0, -0.5], x) + 0.1 * rng.normal(size=n)
    nper = min(n, 3200)
    f, sxx, syy, sxy = welch_spectra(x, y, 400.0, nper)
    f0, sxy0 = signal.csd(x, y, fs=400.0, nperseg=nper, detrend="constant")
    _, sxx0 = signal.welch(x, fs=400.0, nperseg=nper, detrend="constant")
    _, syy0 = signal.welch(y, fs=400.0, nperseg=nper, detrend="constant")
    np.testing.assert_array_equal(f, f0)
    for got, want in ((sxx, sxx0), (syy, syy0), (sxy, sxy0)):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15 * np.abs(want).max())


def test_h1_of_a_known_filter_is_its_frequency_response_where_coherent():
    rng = np.random.default_rng(9)
    fs, n = 400.0, 400 * 600
    x = rng.normal(size=n)
    b, a = signal.butter(2, 8.0, fs=fs)
    y = signal.lfilter(b, a, x) + 0.01 * rng.normal(size=n)
    est = h1_estimate(x, y, fs, np.geomspace(0.5, 20.0, 12))
    _, h = signal.freqz(b, a, worN=est.freq_hz, fs=fs)
    np.testing.assert_allclose(np.abs(est.value), np.abs(h), rtol=0.03)  # band averages of a smooth response
    assert np.all(est.coherence > 0.95)  # the output noise is 1 % of the input; the response falls to 0.14
