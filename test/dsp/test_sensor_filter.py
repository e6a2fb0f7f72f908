"""A sensor's low-pass (moto_vib_ros/dsp/sensor_filter.py) against analytic values and scipy's digital filters.

References: the -3 dB point of a Butterworth and a magnitude-normalised Bessel at the cutoff; the DC group
delay of a first-order (1 / wc) and a second-order Butterworth (sqrt(2) / wc); and scipy's own digital
Butterworth run at a rate 50 x finer on the upsampled signal (a second method, with its own discretisation).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from moto_vib_ros.dsp.sensor_filter import SensorFilter, StreamingFilter

FS = 400.0


def _band_limited(seed: int, seconds: float = 20.0, fs: float = FS) -> np.ndarray:
    """Twenty sines in 0.5-15 Hz, ramped on from rest over 2 s."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, seconds, 1.0 / fs)
    x = sum(np.sin(2 * np.pi * f * t + p) for f, p in zip(rng.uniform(0.5, 15, 20), rng.uniform(0, 6, 20),
                                                              strict=True))
    return x * np.minimum(t / 2.0, 1.0)


@pytest.mark.parametrize("kind", ["butterworth", "bessel"])
@pytest.mark.parametrize("order", [1, 2, 4])
def test_the_cutoff_is_the_minus_3_db_point(kind, order):
    f = SensorFilter(kind, order, 21.0)
    assert abs(f.response(np.array([21.0]))[0]) == pytest.approx(1 / math.sqrt(2), rel=1e-9)
    assert abs(f.response(np.array([0.0]))[0]) == pytest.approx(1.0, rel=1e-12)


def test_dc_group_delay_of_butterworth_filters():
    wc = 2 * math.pi * 20.0
    assert SensorFilter("butterworth", 1, 20.0).group_delay_s(0.0) == pytest.approx(1 / wc, rel=1e-12)
    assert SensorFilter("butterworth", 2, 20.0).group_delay_s(0.0) == pytest.approx(math.sqrt(2) / wc, rel=1e-12)
    # against the phase's numerical derivative at 8 Hz (a second method)
    f = SensorFilter("bessel", 4, 30.0)
    df = 1e-4
    ph = np.unwrap(np.angle(f.response(np.array([8.0 - df, 8.0 + df]))))
    assert f.group_delay_s(8.0) == pytest.approx(-(ph[1] - ph[0]) / (2 * math.pi * 2 * df), rel=1e-6)


@pytest.mark.parametrize("order,cutoff", [(1, 10.0), (2, 20.0), (4, 30.0)])
def test_apply_is_the_causal_filter_from_rest(order, cutoff):
    x = _band_limited(1)
    got = SensorFilter("butterworth", order, cutoff).apply(x, FS)
    up = 50  # scipy's digital Butterworth 50 x finer: its warping is negligible in the band
    sos = signal.butter(order, cutoff, fs=FS * up, output="sos")
    ref = signal.sosfilt(sos, signal.resample_poly(x, up, 1))[::up]
    inner = slice(int(2 * FS), -int(2 * FS))  # resample_poly's own edges
    assert np.max(np.abs(got - ref)[inner]) < 2e-3 * np.std(x)


@pytest.mark.parametrize("order,cutoff", [(1, 10.0), (2, 20.0), (4, 30.0)])
def test_undo_inverts_apply_in_the_band(order, cutoff):
    x = _band_limited(2)
    f = SensorFilter("butterworth", order, cutoff)
    back = f.undo(f.apply(x, FS), FS)
    inner = slice(int(2 * FS), -int(0.25 * FS))  # the last samples' future is not in the record
    assert np.max(np.abs(back - x)[inner]) < 1e-3 * np.std(x)


def test_streaming_filter_sample_by_sample_and_in_blocks_is_the_analog_filter_at_a_high_rate():
    fs = 2000.0
    x = _band_limited(3, 10.0, fs)
    f = SensorFilter("butterworth", 2, 20.0)
    one = StreamingFilter(f, fs)
    by_sample = np.array([one(v) for v in x])
    blocks = StreamingFilter(f, fs)
    by_block = np.concatenate([blocks.block(part) for part in np.array_split(x, 7)])
    assert np.max(np.abs(by_sample - by_block)) < 1e-12
    assert np.max(np.abs(by_sample - f.apply(x, fs))) < 2e-3 * np.std(x)  # the bilinear map, prewarped at fc


@pytest.mark.parametrize("bad", [("fir", 2, 20.0), ("bessel", 0, 20.0), ("butterworth", 9, 20.0),
                                 ("butterworth", 2, -1.0), ("butterworth", 2, float("nan"))])
def test_a_filter_that_cannot_be_is_refused(bad):
    with pytest.raises(ValueError, match="expected"):
        SensorFilter(*bad)
