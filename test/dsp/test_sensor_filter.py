"""A sensor's low-pass (moto_vib_ros/dsp/sensor_filter.py) against analytic values and scipy's digital filters.

References: the -3 dB point of a Butterworth and a magnitude-normalised Bessel at the cutoff; the DC group
delay of a first-order (1 / wc) and a second-order Butterworth (sqrt(2) / wc); and scipy's own digital
Butterworth run at a rate 50 x finer on the upsampled signal (a second method, with its own discretisation);
for a moving average, the mean over its window computed by integrating the signal numerically at 100 kHz.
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


@pytest.mark.parametrize("kind", ["butterworth", "bessel", "moving_average"])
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


def test_a_moving_average_is_the_mean_over_its_window():
    """The response of an average over T = 0.4429 / fc (sinc, -3 dB at fc): magnitude and phase of the mean of
    sin(2 pi f t) over [t - T, t], integrated numerically (cumulative trapezoid at 100 kHz)."""
    f = SensorFilter("moving_average", 1, 27.68)
    assert f.window_s == pytest.approx(0.44295 / 27.68, rel=1e-4)
    assert f.group_delay_s(5.0) == pytest.approx(f.window_s / 2, rel=1e-12)
    fine = 100_000.0
    t = np.arange(0.0, 0.5, 1.0 / fine)
    n = round(f.window_s * fine)
    for freq in (3.0, 12.0, 27.68, 40.0):
        x = np.sin(2 * np.pi * freq * t)
        c = np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) / fine)])
        mean = (c[n:] - c[:-n]) / (n / fine)  # at t[n:]
        h = f.response(np.array([freq]))[0]
        ref = np.abs(h) * np.sin(2 * np.pi * freq * t[n:] + np.angle(h))
        assert np.max(np.abs(mean - ref)) < 1e-3, freq


def test_a_moving_average_streams_as_the_mean_of_the_samples_joined_by_lines():
    """Its FIR at a stream's rate is exact on a signal linear between samples (a polyline: its mean over the
    window integrated at 200 x the rate), for whole and fractional windows; sample by sample = in blocks."""
    fs = 400.0
    rng = np.random.default_rng(4)
    x = np.concatenate([np.zeros(20), rng.normal(size=380)])
    for cutoff in (27.68, 30.0):  # 16.0 ms (6.4 samples), 14.8 ms
        f = SensorFilter("moving_average", 1, cutoff)
        up = 200
        tf = np.arange((x.size - 1) * up + 1) / (fs * up)
        xf = np.interp(tf, np.arange(x.size) / fs, x)
        c = np.concatenate([[0.0], np.cumsum(0.5 * (xf[1:] + xf[:-1]) / (fs * up))])
        w = f.window_s
        k = np.arange(40, x.size)
        ref = (np.interp(k / fs, tf, c) - np.interp(k / fs - w, tf, c)) / w
        got = np.convolve(x, f.fir(fs))[: x.size]
        assert np.max(np.abs(got[k] - ref)) < 1e-4 * np.std(x), cutoff
        one, blocks = StreamingFilter(f, fs), StreamingFilter(f, fs)
        by_sample = np.array([one(v) for v in x])
        by_block = np.concatenate([blocks.block(part) for part in np.array_split(x, 7)])
        assert np.max(np.abs(by_sample - got)) < 1e-10 and np.max(np.abs(by_block - got)) < 1e-10


@pytest.mark.parametrize("bad", [("fir", 2, 20.0), ("bessel", 0, 20.0), ("butterworth", 9, 20.0),
                                 ("butterworth", 2, -1.0), ("butterworth", 2, float("nan"))])
def test_a_filter_that_cannot_be_is_refused(bad):
    with pytest.raises(ValueError, match="expected"):
        SensorFilter(*bad)
