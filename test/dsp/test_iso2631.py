"""ISO 2631-1 weightings and evaluation quantities against the standard's values and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from moto_vib_ros.dsp.iso2631 import (
    ACTION_A8,
    LIMIT_A8,
    RunningExposure,
    sos_deviation_db,
    summarise,
    weighted_acceleration,
    weighting_response,
    weighting_sos,
)

# ISO 2631-1 Table 3 (Wk x 1000).
WK_TABLE = {0.5: 418, 1: 482, 2: 531, 4: 967, 5: 1039, 6.3: 1054, 8: 1036, 10: 988, 12.5: 902, 16: 768,
            20: 636, 31.5: 405, 63: 186}
# ISO 2631-1 Table 3 (Wd x 1000) at the frequencies below its transition.
WD_TABLE = {0.5: 853, 1: 1011, 2: 890, 4: 512}


# The README's figure: within 0.01 dB of the table (whose 3-digit values are themselves rounded by up
# to 0.1 %, 0.01 dB, at 0.5 Hz).
@pytest.mark.parametrize(("f", "value"), list(WK_TABLE.items()))
def test_wk_table(f, value):
    assert abs(20 * np.log10(abs(weighting_response(f, "Wk")) * 1000 / value)) < 0.01


@pytest.mark.parametrize(("f", "value"), list(WD_TABLE.items()))
def test_wd_table(f, value):
    assert abs(20 * np.log10(abs(weighting_response(f, "Wd")) * 1000 / value)) < 0.01


def test_wd_velocity_proportional_above_transition():
    """Above f4 = 2 Hz Wd falls as 1/f (acceleration -> velocity): an octave halves it."""
    r = abs(weighting_response(32.0, "Wd")) / abs(weighting_response(16.0, "Wd"))
    assert r == pytest.approx(0.5, rel=0.01)


@pytest.mark.parametrize("fs", [100.0, 256.0, 400.0, 1000.0, 2500.0, 5000.0, 10000.0, 20000.0])
@pytest.mark.parametrize("weighting", ["Wk", "Wd"])
def test_digital_filter_within_044_db_to_fs_over_10(fs, weighting):
    """The README's figure: the SOS filter within 0.44 dB of the analytic weighting, 0.5 Hz to fs/10,
    for 100 Hz to 20 kHz."""
    assert sos_deviation_db(fs, weighting) < 0.44


@pytest.mark.parametrize("fs", [2500.0, 5000.0])
def test_ba_polynomial_fails_where_sos_holds(fs):
    """Why second-order sections: the same Wk as one 8th-order (b, a) is wrong (here even unstable)."""
    sos = weighting_sos(fs, "Wk")
    b, a = signal.sos2tf(sos)
    _, h_ba = signal.freqz(b, a, worN=[0.5, 1.0], fs=fs)
    _, h_sos = signal.sosfreqz(sos, worN=[0.5, 1.0], fs=fs)
    assert np.max(np.abs(20 * np.log10(np.abs(h_ba) / np.abs(h_sos)))) > 3.0
    assert np.max(np.abs(np.roots(a))) >= 1.0
    assert np.max(np.abs(np.roots(sos[:, 3:].ravel()[:3]))) < 1.0


@pytest.mark.parametrize(("f", "fs"), [(1.0, 400.0), (4.0, 400.0), (8.0, 1000.0), (16.0, 250.0), (0.8, 500.0)])
def test_sine_gives_weighting_magnitude(f, fs):
    """A 1 m/s^2 r.m.s. sine at f gives a_w = |Wk(f)| within 1 %."""
    t = np.arange(0, 80, 1 / fs)
    a = math.sqrt(2) * np.sin(2 * np.pi * f * t)
    aw, _ = weighted_acceleration(t, a)
    keep = t >= 20  # past the high-pass transient
    s = summarise(t[keep], aw[keep])
    assert s.aw_rms == pytest.approx(abs(weighting_response(f, "Wk")), rel=0.01)


def test_vdv_and_mtvv_closed_forms():
    fs, A, T = 1000.0, 2.0, 40.0
    t = np.arange(0, T, 1 / fs)
    x = A * np.sin(2 * np.pi * 5 * t)
    s = summarise(t, x)
    assert s.vdv == pytest.approx((3 * A**4 * T / 8) ** 0.25, rel=1e-3)  # int sin^4 = 3T/8
    assert s.mtvv == pytest.approx(A / math.sqrt(2), rel=1e-3)
    assert s.crest_factor == pytest.approx(math.sqrt(2), rel=1e-3)
    # A 0.4 s burst in 10 s of silence: MTVV (1 s) = rms of the sine x sqrt(0.4 / 1).
    burst = np.where((t >= 5) & (t < 5.4), x, 0.0)
    sb = summarise(t, burst)
    assert sb.mtvv == pytest.approx(A / math.sqrt(2) * math.sqrt(0.4), rel=2e-3)
    assert sb.vdv == pytest.approx((3 * A**4 * 0.4 / 8) ** 0.25, rel=2e-3)
    assert sb.mtvv_ratio > 1.5 and sb.additional_methods_needed


def test_daily_exposure_and_times_to_limits():
    t = np.arange(0, 60, 0.001)
    x = 0.7 * math.sqrt(2) * np.sin(2 * np.pi * 5 * t)  # a_w = 0.7 m/s^2
    s = summarise(t, x, daily_exposure_s=2 * 3600)
    assert s.a8 == pytest.approx(0.7 * math.sqrt(2 / 8), rel=1e-3)
    assert s.time_to_action_a8_s == pytest.approx(8 * 3600 * (ACTION_A8 / 0.7) ** 2, rel=1e-3)
    assert s.time_to_limit_a8_s == pytest.approx(8 * 3600 * (LIMIT_A8 / 0.7) ** 2, rel=1e-3)
    assert s.time_to_action_vdv_s == pytest.approx(60 * (9.1 / s.vdv) ** 4, rel=1e-9)


def test_running_exposure_equals_offline():
    rng = np.random.default_rng(2)
    fs = 400.0
    t = 1000.0 + np.arange(0, 30, 1 / fs)
    a = signal.lfilter([1.0], [1.0, -0.95], rng.standard_normal(t.size))
    live = RunningExposure()
    for ti, ai in zip(t, a, strict=True):
        live.push(ti, ai)
    live.flush()
    aw, _ = weighted_acceleration(t, a)
    off = summarise(t, aw)
    assert live.aw_rms == pytest.approx(off.aw_rms, rel=1e-9)
    assert live.vdv == pytest.approx(off.vdv, rel=1e-9)
    assert live.mtvv == pytest.approx(off.mtvv, rel=1e-3)
    assert live.level() == (2 if off.a8 >= LIMIT_A8 else 1 if off.a8 >= ACTION_A8 else 0)


def test_live_exposure_on_sample_bag_matches_offline():
    """The pipeline fed the sample bag (as the node is) ends with the offline ISO 2631-1 figures."""
    from moto_vib_ros import topics as T
    from moto_vib_ros.analysis.exposure import exposure_of_bag
    from moto_vib_ros.live.pipeline import LivePipeline
    from moto_vib_ros.model import package_share
    from moto_vib_ros.recording.dataset import load_bag

    bag = package_share() / "bags" / "iso8608_class_c"
    ride = load_bag(bag, [T.ROAD_FRONT, T.IMU_SEAT])
    events = sorted((t, topic, v) for topic in (T.ROAD_FRONT, T.IMU_SEAT)
                    for t, v in zip(ride.streams[topic].t, ride.streams[topic].v, strict=True))
    p = LivePipeline()
    last = {}
    for t, topic, v in events:
        for pub in p.push(topic, t, v):
            if pub.topic in T.EXPOSURE_TOPICS.values():
                last[pub.topic] = pub.value
    p.exposure["measured"].flush()
    offline, _ = exposure_of_bag(bag)
    off = offline["offline"]
    live = p.exposure["measured"]
    assert live.a8 == pytest.approx(off["a8"], rel=0.01)
    assert live.vdv == pytest.approx(off["vdv"], rel=0.01)
    assert last[T.EXPOSURE_TOPICS["measured"]][1] == pytest.approx(off["a8"], rel=0.01)  # last publication
    expected_level = 2 if off["a8"] >= 1.15 else 1 if off["a8"] >= 0.5 else 0
    assert p.diagnostics()["exposure"]["measured"]["level"] == expected_level
    assert T.EXPOSURE_TOPICS["predicted"] in last
