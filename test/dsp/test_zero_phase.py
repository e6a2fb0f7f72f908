"""The zero-phase filter against scipy.signal.sosfiltfilt, the reference it reimplements."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from moto_vib_ros.dsp.zero_phase import ZeroPhaseFilter

FILTERS = {
    "band 0.5-20 Hz at 400 Hz, order 4": signal.butter(4, (0.5, 20.0), btype="bandpass", fs=400.0, output="sos"),
    "low-pass of odd order (a pole at the origin)": signal.butter(3, 30.0, fs=400.0, output="sos"),
    "Bessel high-pass": signal.bessel(6, 2.0, btype="highpass", fs=1000.0, output="sos"),
}


@pytest.mark.parametrize("name", FILTERS)
@pytest.mark.parametrize("shape", [(60,), (240_000,), (20_000, 3)])
def test_the_output_is_sosfiltfilts_to_the_last_bit(name, shape):
    sos = FILTERS[name]
    x = np.random.default_rng(3).normal(size=shape).cumsum(axis=0)
    assert np.array_equal(ZeroPhaseFilter(sos)(x), signal.sosfiltfilt(sos, x, axis=0))


def test_a_signal_no_longer_than_the_pad_is_refused_as_scipy_refuses_it():
    sos = FILTERS["band 0.5-20 Hz at 400 Hz, order 4"]
    f = ZeroPhaseFilter(sos)
    assert f.padlen == 27
    with pytest.raises(ValueError, match="padlen, which is 27"):
        f(np.zeros(27))
    with pytest.raises(ValueError, match="padlen, which is 27"):
        signal.sosfiltfilt(sos, np.zeros(27))
    with pytest.raises(ValueError, match="n_sections, 6"):
        ZeroPhaseFilter(np.zeros((2, 5)))
