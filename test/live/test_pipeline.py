"""The live pipeline without ROS: exact predictions, running spectra, and every kind of bad input."""

# Over 400 lines: the live pipeline's parts, each tested through its one push path.
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from moto_vib_ros import topics as T
from moto_vib_ros.dynamics.frequency import rider_responses
from moto_vib_ros.dynamics.simulate import simulate
from moto_vib_ros.dynamics.statespace import prescribed_motion_state_space
from moto_vib_ros.live.pipeline import LivePipeline, PipelineConfig
from moto_vib_ros.live.running_spectra import GridResampler


def _road(n: int, fs: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return signal.lfilter([1.0], [1.0, -0.995], rng.standard_normal(n)) * 2e-4  # SYNTHETIC road


def _values(pubs, topic):
    return np.array([(p.stamp, p.value) for p in pubs if p.topic == topic])


def _assert_no_nan(pubs):
    for p in pubs:
        if p.kind == "spectrum":
            e = p.value
            assert np.all(np.isfinite(e.freq_hz)) and np.all(np.isfinite(e.coherence))
        else:
            assert np.all(np.isfinite(np.atleast_1d(p.value))), p


def test_road_mode_equals_batch_with_rear_stream(paper_model):
    """Front and rear at the same 500 Hz stamps, rear arriving after front: predictions equal the
    batch engine on the same input."""
    fs, n = 500.0, 5000
    t = 100.0 + np.arange(n) / fs
    front, rear = _road(n, fs, 1), _road(n, fs, 2)
    p = LivePipeline()
    pubs = []
    for k in range(n):
        pubs += p.push(T.ROAD_FRONT, t[k], front[k])
        pubs += p.push(T.ROAD_REAR, t[k], rear[k])
    ref = simulate(p.ss, t, np.column_stack([front, rear]), outputs=["acc.seat", "acc.head", "seat_force"])
    for topic, col in ((T.PRED_SEAT_ACCEL, "acc.seat"), (T.PRED_HEAD_ACCEL, "acc.head"),
                       (T.PRED_SEAT_FORCE, "seat_force")):
        got = _values(pubs, topic)
        np.testing.assert_array_equal(got[:, 0], t)
        assert np.max(np.abs(got[:, 1] - ref[col])) <= 1e-9 * np.max(np.abs(ref[col]))
    _assert_no_nan(pubs)


def test_front_only_without_rear_publisher_predicts_at_once(paper_model):
    """Told that nobody publishes /road/rear, the pipeline predicts from the first front sample (no
    sync_timeout_s wait), with the same values as one that waited (rear = front, eq. 2); a rear stream
    that starts later is used from its first sample."""
    fs, n = 1000.0, 2000
    t = 50.0 + np.arange(n) / fs
    front = _road(n, fs, 3)
    waited, told, front_only = LivePipeline(), LivePipeline(), LivePipeline()
    told.secondary_absent()
    front_only.secondary_absent()
    first = told.push(T.ROAD_FRONT, t[0], front[0])
    assert [q.topic for q in first if q.kind == "accel"] == [T.PRED_SEAT_ACCEL, T.PRED_HEAD_ACCEL]
    assert waited.push(T.ROAD_FRONT, t[0], front[0]) == []  # waits for a rear sample
    pubs_w, pubs_t = [], list(first)
    for k in range(1, n):
        pubs_w += waited.push(T.ROAD_FRONT, t[k], front[k])
        pubs_t += told.push(T.ROAD_FRONT, t[k], front[k])
        front_only.push(T.ROAD_FRONT, t[k], front[k])
    a, b = _values(pubs_w, T.PRED_HEAD_ACCEL), _values(pubs_t, T.PRED_HEAD_ACCEL)
    assert b.shape[0] == n and a.shape[0] > n - 5
    # the waiting pipeline steps its queued samples as one block: the same recursion to rounding
    np.testing.assert_allclose(a[:, 1], b[: a.shape[0], 1], rtol=0, atol=1e-9 * np.max(np.abs(b[:, 1])))
    ref = simulate(told.ss, t, np.column_stack([front, front]), outputs=["acc.head"])
    assert np.max(np.abs(b[:, 1] - ref["acc.head"])) <= 1e-9 * np.max(np.abs(ref["acc.head"]))
    late, late_front_only = [], []
    for k in range(n, n + 1000):  # now a rear stream appears, 2 ms behind its front samples
        tk = 50.0 + k / fs
        late += told.push(T.ROAD_FRONT, tk, 0.0)
        late += told.push(T.ROAD_REAR, tk - 0.002, 1e-3)
        late_front_only += front_only.push(T.ROAD_FRONT, tk, 0.0)
    assert told.diagnostics()["streams"][T.ROAD_REAR]["accepted"] == 1000
    with_rear = _values(late, T.PRED_HEAD_ACCEL)  # the last 2 front samples wait for their rear
    step = with_rear[:, 1] - _values(late_front_only, T.PRED_HEAD_ACCEL)[: with_rear.shape[0], 1]
    assert np.max(np.abs(step)) > 0.05  # the 1 mm rear step reached the rider's head [m/s^2]


def test_rear_at_its_own_rate_is_interpolated(paper_model):
    """Rear at 200 Hz, front at 1 kHz: rear is linearly interpolated at the front stamps."""
    t_f = np.arange(4000) / 1000.0
    t_r = np.arange(800) / 200.0
    front = 1e-3 * np.sin(2 * np.pi * 2 * t_f)
    rear = 1e-3 * np.sin(2 * np.pi * 2 * t_r - 0.5)
    events = sorted([(x, T.ROAD_FRONT, v) for x, v in zip(t_f, front, strict=True)]
                    + [(x, T.ROAD_REAR, v) for x, v in zip(t_r, rear, strict=True)], key=lambda e: (e[0], e[1]))
    p = LivePipeline()
    pubs = [q for tt, topic, v in events for q in p.push(topic, tt, v)]
    got = _values(pubs, T.PRED_HEAD_ACCEL)
    keep = t_f <= t_r[-1]
    u = np.column_stack([front[keep], np.interp(t_f[keep], t_r, rear)])
    ref = simulate(p.ss, t_f[keep], u, outputs=["acc.head"])
    np.testing.assert_allclose(got[: keep.sum(), 1], ref["acc.head"], rtol=0, atol=1e-9 * np.abs(ref.y).max())


def test_imu_seat_mode_equals_prescribed_batch(paper_model):
    fs, n = 400.0, 4000
    t = np.arange(n) / fs
    a_seat = signal.lfilter([1.0], [1.0, -0.9], np.random.default_rng(3).standard_normal(n))
    p = LivePipeline(PipelineConfig(mode="imu_seat"))
    pubs = [q for k in range(n) for q in p.push(T.IMU_SEAT, t[k], a_seat[k] + paper_model.gravity)]
    ss = prescribed_motion_state_space(paper_model, ["seat"])
    ref = simulate(ss, t, a_seat, outputs=["acc.head"])
    got = _values(pubs, T.PRED_HEAD_ACCEL)
    assert np.max(np.abs(got[:, 1] - ref["acc.head"])) <= 1e-9 * np.abs(ref.y).max()


def test_a_model_with_a_backrest_runs_in_road_mode_and_is_refused_in_imu_seat_mode(paper_model):
    """An element across the seat (chassis - upper torso): the road mode's seat force is the batch model's (the
    pad's share, eq. 14 less the backrest's); imu_seat mode would need the chassis motion, so it says so."""
    from moto_vib_ros.model.effects import MissingElement

    model = paper_model.with_effects(MissingElement(("chassis", "upper_torso"), 8000.0, 300.0))
    with pytest.raises(ValueError, match="joins the rider to chassis across the seat"):
        LivePipeline(PipelineConfig(mode="imu_seat"), model)
    fs, n = 400.0, 3000
    t = 50.0 + np.arange(n) / fs
    road = _road(n, fs, 8)
    p = LivePipeline(PipelineConfig(), model)
    pubs = [q for k in range(n) for q in p.push(T.ROAD_FRONT, t[k], road[k])]
    from moto_vib_ros.dynamics.nonlinear import simulate_model

    ref = simulate_model(model, t, road, ["seat_force"])["seat_force"]
    got = _values(pubs, T.PRED_SEAT_FORCE)
    k = np.searchsorted(t, got[:, 0])
    assert got.shape[0] > n // 2
    np.testing.assert_allclose(got[:, 1], ref[k], rtol=0, atol=1e-6 * np.abs(ref).max())  # dynamic part


@pytest.mark.parametrize(("fs", "seed"), [(1000.0, 4), (333.0, 5)])
def test_running_model_sth_converges_to_analytic(paper_model, fs, seed):
    n = int(150 * fs)
    t = np.arange(n) / fs
    road = _road(n, fs, seed)
    p = LivePipeline()
    last = None
    for k in range(n):
        for q in p.push(T.ROAD_FRONT, t[k], road[k]):
            if q.topic == T.SPECTRUM_TOPICS[("sth", "model")]:
                last = q.value
    assert last is not None and last.n_averages > 10
    ref = rider_responses(paper_model, last.freq_hz).sth.magnitude
    ok = last.coherence > 0.9
    assert ok.sum() >= 20
    assert np.max(np.abs(last.magnitude[ok] / ref[ok] - 1)) < 0.05


def test_grid_resampler_is_interval_average():
    r = GridResampler(100.0)
    t = np.arange(0, 1.0, 1 / 730.0)  # irregular relative to the grid
    v = 3.0 + 2.0 * t
    out = [s for ti, vi in zip(t, v, strict=True) for s in r.push(ti, vi)]
    ks = np.array([k for k, _ in out])
    vals = np.array([x for _, x in out])
    centres = (ks - 0.5) / 100.0  # a linear signal's interval average is its value mid-interval
    np.testing.assert_allclose(vals[1:], 3.0 + 2.0 * centres[1:], rtol=1e-12)


def _feed(p: LivePipeline, events):
    pubs = []
    for topic, stamp, value in events:
        pubs += p.push(topic, stamp, value)
    return pubs


def test_bad_values_are_rejected_and_counted():
    p = LivePipeline()
    ev = [(T.ROAD_FRONT, 0.001 * k, 1e-3) for k in range(400)]
    ev += [(T.ROAD_FRONT, 0.41, math.nan), (T.ROAD_FRONT, 0.411, math.inf), (T.ROAD_FRONT, math.nan, 0.0),
           (T.ROAD_FRONT, 0.412, 15.0),  # 15 mm sent as metres
           (T.IMU_SEAT, 0.05, 9.81 * 50),  # 50 g
           (T.SEAT_FORCE, 0.05, -1e6),
           (T.ROAD_FRONT, 0.399, 1e-3),  # duplicate stamp
           (T.ROAD_FRONT, 0.35, 1e-3)]  # out of order (by less than the jump threshold)
    pubs = _feed(p, ev)
    d = p.diagnostics()["streams"]
    assert d[T.ROAD_FRONT]["rejected"] == {"non_finite": 3, "out_of_range": 1, "duplicate_stamp": 1, "out_of_order": 1}
    assert d[T.IMU_SEAT]["rejected"] == {"out_of_range": 1}
    assert d[T.SEAT_FORCE]["rejected"] == {"out_of_range": 1}
    assert len(_values(pubs, T.PRED_SEAT_ACCEL)) == 400  # every good sample, none of the bad
    _assert_no_nan(pubs)


def test_jump_backwards_resets_and_replays_identically():
    """A looped replay (stamps jump back): once JUMP_CONFIRM samples confirm the new time line the state
    resets, and the second pass predicts what a fresh pipeline predicts from the confirming sample on."""
    from moto_vib_ros.dsp.conditioning import JUMP_CONFIRM

    t = np.arange(2000) / 1000.0
    road = _road(t.size, 1000.0, 6)
    p = LivePipeline()
    _feed(p, [(T.ROAD_FRONT, a, b) for a, b in zip(t, road, strict=True)])
    second = _values(_feed(p, [(T.ROAD_FRONT, a, b) for a, b in zip(t, road, strict=True)]), T.PRED_HEAD_ACCEL)
    k = JUMP_CONFIRM - 1  # samples held back while the jump is unconfirmed
    fresh = _values(_feed(LivePipeline(), [(T.ROAD_FRONT, a, b) for a, b in zip(t[k:], road[k:], strict=True)]),
                    T.PRED_HEAD_ACCEL)
    d = p.diagnostics()
    assert d["counters"]["resets"] == 1
    assert d["streams"][T.ROAD_FRONT]["events"] == {"time_jump_backwards": 1}
    assert d["streams"][T.ROAD_FRONT]["rejected"] == {"outlier_stamp": k}
    np.testing.assert_array_equal(second[:, 0], fresh[:, 0])
    # the fresh pipeline steps the samples it held for sync_timeout_s as one block: equal to rounding
    np.testing.assert_allclose(second[:, 1], fresh[:, 1], rtol=0, atol=1e-9 * np.max(np.abs(fresh[:, 1])))


@pytest.mark.parametrize("outlier", [1e8, 0.0, -1.0, 1.0e9 + 86400.0])
def test_single_outlier_stamps_are_rejected_not_obeyed(outlier):
    """20 single far-off stamps in 2 s of 1 kHz road (far future, zero, negative, a day later): each is
    rejected and counted, nothing resets, and the predictions equal those of the clean stream."""
    t = 1.0e9 + np.arange(2000) / 1000.0
    road = _road(t.size, 1000.0, 8)
    clean = [(T.ROAD_FRONT, a, b) for a, b in zip(t, road, strict=True)]
    dirty = list(clean)
    for i in range(50, 2000, 100):
        dirty.insert(i + len(dirty) - len(clean), (T.ROAD_FRONT, outlier, 1e-3))
    p = LivePipeline()
    got = _values(_feed(p, dirty), T.PRED_HEAD_ACCEL)
    ref = _values(_feed(LivePipeline(), clean), T.PRED_HEAD_ACCEL)
    d = p.diagnostics()
    assert d["counters"]["resets"] == 0 and d["counters"]["gap_restarts"] == 0
    assert d["streams"][T.ROAD_FRONT]["rejected"] == {"outlier_stamp": 20}
    assert d["streams"][T.ROAD_FRONT]["accepted"] == 2000
    np.testing.assert_array_equal(got, ref)


@pytest.mark.parametrize("mode", ["road", "imu_seat", "imu_axles"])
def test_a_sample_a_day_later_costs_no_memory_in_any_mode(mode):
    """A stamp a day later - alone, then continued - never makes work or memory grow with the stamp
    difference (a spectrum resampler filling the whole gap would): bounded by configuration."""
    import tracemalloc

    drivers = {"road": [T.ROAD_FRONT, T.ROAD_REAR], "imu_seat": [T.IMU_SEAT],
               "imu_axles": [T.IMU_FRONT_AXLE, T.IMU_REAR_AXLE]}[mode]
    inputs = drivers + [t for t in (T.IMU_SEAT, T.IMU_HEAD, T.SEAT_FORCE) if t not in drivers]
    p = LivePipeline(PipelineConfig(mode=mode))

    def sample(topic, stamp, k):
        base = 9.80665 if "imu" in topic else 700.0 if topic == T.SEAT_FORCE else 0.0
        return p.push(topic, stamp, base + 1e-3 * math.sin(0.3 * k))

    for k in range(4000):
        for topic in inputs:
            sample(topic, 1.0e9 + k / 1000.0, k)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for topic in inputs:
        sample(topic, 1.0e9 + 4.0 + 86400.0, 0)  # alone: an outlier
    for k in range(4001, 4100):
        for topic in inputs:
            sample(topic, 1.0e9 + k / 1000.0, k)  # the old time line goes on
    for k in range(200):
        for topic in inputs:
            sample(topic, 1.0e9 + 86400.0 + k / 1000.0, k)  # continued: a confirmed jump forwards
    grown = sum(s.size_diff for s in tracemalloc.take_snapshot().compare_to(before, "filename"))
    tracemalloc.stop()
    assert grown < 2_000_000, f"{grown / 1e6:.1f} MB"  # a day at 200 Hz of grid points would be ~1 GB
    d = p.diagnostics()
    assert d["counters"]["resets"] == 1
    assert d["streams"][inputs[0]]["events"].get("time_jump_forwards") == 1


def test_gap_restarts_from_rest():
    p = LivePipeline()
    ev = [(T.ROAD_FRONT, 0.001 * k, 0.01) for k in range(500)]
    ev += [(T.ROAD_FRONT, 2.0 + 0.001 * k, 0.03) for k in range(500)]  # 1.5 s gap, a new plateau
    pubs = _feed(p, ev)
    assert p.diagnostics()["streams"][T.ROAD_FRONT]["events"] == {"gap": 1}
    assert p.diagnostics()["counters"]["gap_restarts"] == 1
    head = _values(pubs, T.PRED_HEAD_ACCEL)
    # Restarting at rest on the new plateau: no spurious transient from interpolating across the gap.
    assert np.max(np.abs(head[500:, 1])) < 1e-9


def test_stream_that_stops_and_imu_gravity_offset(paper_model):
    """The rear stream stops: front samples go on (rear held, counted). An IMU reporting without
    gravity (0 at rest instead of +9.81) still gives finite, mean-free residuals."""
    p = LivePipeline()
    pubs = []
    for k in range(3000):
        t = k / 1000.0
        pubs += p.push(T.ROAD_FRONT, t, 1e-3 * np.sin(2 * np.pi * 3 * t))
        if k < 1000:
            pubs += p.push(T.ROAD_REAR, t, 1e-3 * np.sin(2 * np.pi * 3 * t))
        pubs += p.push(T.IMU_HEAD, t + 0.0005, 0.2 * np.sin(2 * np.pi * 3 * t))  # no gravity in it
    assert len(_values(pubs, T.PRED_HEAD_ACCEL)) >= 2899  # stale rear: held after sync_timeout_s
    assert p.counters["secondary_stale"] > 0
    resid = _values(pubs, T.RESID_HEAD_ACCEL)
    assert resid.shape[0] > 2500
    assert abs(np.mean(resid[-1000:, 1])) < 0.05  # the running mean took the offset out
    _assert_no_nan(pubs)


def test_random_fuzz_never_raises_or_publishes_nan():
    rng = np.random.default_rng(123)
    topics = list(T.INPUT_TYPES)
    for mode in ("road", "imu_seat", "imu_axles"):
        p = LivePipeline(PipelineConfig(mode=mode))
        t = 0.0
        pubs = []
        for _ in range(6000):
            topic = topics[rng.integers(len(topics))]
            r = rng.random()
            if r < 0.02:
                stamp = t - rng.uniform(0, 3)  # backwards, small or large
            elif r < 0.03:
                stamp = t + rng.uniform(0.5, 5)  # gap
            elif r < 0.04:
                stamp = float(rng.choice([math.nan, math.inf, -math.inf]))
            else:
                stamp = t + rng.uniform(0, 0.004)
            base = 9.80665 if "imu" in topic else (600.0 if "force" in topic else 0.0)
            value = float(rng.choice([math.nan, math.inf, 1e9])) if rng.random() < 0.03 else base + rng.normal(0, 0.5)
            if "road" in topic:
                value = value * 1e-3 if math.isfinite(value) else value
            pubs += p.push(topic, stamp, value)
            if math.isfinite(stamp):
                t = max(t, stamp)
        _assert_no_nan(pubs)
        d = p.diagnostics()
        assert sum(sum(s["rejected"].values()) for s in d["streams"].values()) > 100


def test_stream_bandpass_equals_scipy_on_a_uniform_stream():
    """The per-sample biquads are scipy's sosfilt (second method), designed at the stream's rate."""
    from moto_vib_ros.dsp.conditioning import StreamBandpass

    fs = 250.0
    rng = np.random.default_rng(3)
    x = rng.normal(size=2000)
    t = np.arange(x.size) / fs
    bp = StreamBandpass((0.5, 20.0), order=2, channels=1)
    got = [bp(ti, (xi,)) for ti, xi in zip(t, x, strict=True)]
    assert all(g is None for g in got[:16])
    y = np.array([g[0] for g in got[16:]])
    ref = signal.sosfilt(signal.butter(2, (0.5, 20.0), "bandpass", fs=fs, output="sos"), x[16:])
    np.testing.assert_allclose(y, ref, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("fs", [100.0, 1000.0])
def test_running_nrmse_counts_only_the_band(fs):
    """A 60 Hz residual (out of band) leaves the NRMSE at the in-band error: 10 % of a 5 Hz sine."""
    from moto_vib_ros.dsp.conditioning import RunningNrmse

    t = np.arange(0, 40, 1 / fs) + 0.3 * rng_jitter(fs, 40)
    m = np.sin(2 * np.pi * 5 * t)
    r = 0.1 * np.sin(2 * np.pi * 5 * t + 1.0) + (2.0 * np.sin(2 * np.pi * 60 * t) if fs > 150 else 0.0)
    nr = RunningNrmse(tau_s=5.0)
    for ti, mi, ri in zip(t, m, r, strict=True):
        nr.update(ti, mi, ri)
    assert nr.value == pytest.approx(0.1, rel=0.05)  # order 4: the 60 Hz line is -38 dB
    broadband = RunningNrmse(tau_s=5.0, band_hz=None)
    for ti, mi, ri in zip(t, m, r, strict=True):
        broadband.update(ti, mi, ri)
    assert broadband.value > (2.0 if fs > 150 else 0.09)


def rng_jitter(fs: float, duration: float) -> np.ndarray:
    """Stamp jitter of +-50 % of a step (irregular stamps, still increasing)."""
    n = round(duration * fs)
    return np.random.default_rng(5).uniform(-0.5, 0.5, n) / fs


def test_latency_histogram_percentiles_within_its_bin_width():
    """The node's since-start latency percentiles (flat memory) against numpy on the same samples."""
    from moto_vib_ros.dsp.conditioning import LatencyHistogram

    x = np.random.default_rng(1).lognormal(np.log(1e-3), 1.2, 50_000)  # 1 ms median, a long tail [s]
    h = LatencyHistogram()
    for v in x:
        h.add(float(v))
    for q in (50.0, 99.0, 99.9):
        exact = np.percentile(x, q, method="inverted_cdf")  # the nearest-rank percentile the bins count
        assert 1.0 <= h.percentile(q) / exact <= LatencyHistogram.RATIO + 1e-9
    qs = [0.0, 50.0, 99.0, 99.9, 100.0]

    def walked(q: float) -> float:  # the bins walked one by one up to the rank, a second method
        rank, seen = math.ceil(q / 100.0 * h.n), 0
        for i, c in enumerate(h.counts):
            seen += c
            if seen >= rank:
                return min(h.LOWEST_S * h.RATIO**i, h.max_s)
        return h.max_s

    assert h.percentiles(qs) == [walked(q) for q in qs]
    assert h.percentile(100.0) == h.max_s == x.max() and h.n == x.size
    many = LatencyHistogram()  # the block path's one update per block: the same bins
    for k in range(0, x.size, 64):
        many.add_many(x[k : k + 64])
    assert many.counts == h.counts and many.n == h.n and many.max_s == h.max_s


def test_recent_values_hold_what_a_bounded_deque_holds():
    """The node's latency window (a ring) against collections.deque(maxlen) fed the same appends and
    extends, across the wrap and with an extend longer than the window."""
    from collections import deque

    from moto_vib_ros.dsp.conditioning import RecentValues

    rng = np.random.default_rng(2)
    ring, ref = RecentValues(100), deque(maxlen=100)
    assert len(ring) == 0 and ring.values().size == 0
    for _ in range(300):
        if rng.random() < 0.5:
            v = float(rng.random())
            ring.append(v)
            ref.append(v)
        else:
            xs = rng.random(int(rng.integers(0, 250)))
            ring.extend(xs)
            ref.extend(xs.tolist())
        assert len(ring) == len(ref)
        np.testing.assert_array_equal(np.sort(ring.values()), np.sort(np.array(ref)))


def test_dashboard_topics_are_the_recorded_ones_rearranged():
    """measured = predicted + residual at the measured stamp, with no gravity in it; the curve and the
    band means are the spectrum's own numbers (the bundled SYNTHETIC sample ride, as the node gets it)."""
    from moto_vib_ros.model import package_share
    from moto_vib_ros.recording.bagio import read_raw
    from moto_vib_ros.recording.cdr import decode_scalar

    p = LivePipeline()
    pubs = []
    for topic, _, _, data in read_raw(package_share() / "bags" / "iso8608_class_c"):
        if topic in T.INPUT_TYPES:
            pubs += p.push(topic, *decode_scalar(T.INPUT_TYPES[topic], data))
    _assert_no_nan(pubs)
    for meas, resid, pred in ((T.MEAS_SEAT_ACCEL, T.RESID_SEAT_ACCEL, T.PRED_SEAT_ACCEL),
                              (T.MEAS_HEAD_ACCEL, T.RESID_HEAD_ACCEL, T.PRED_HEAD_ACCEL),
                              (T.MEAS_SEAT_FORCE, T.RESID_SEAT_FORCE, T.PRED_SEAT_FORCE)):
        m, r, pr = _values(pubs, meas), _values(pubs, resid), _values(pubs, pred)
        assert m.shape[0] > 10000
        np.testing.assert_array_equal(m[:, 0], r[:, 0])
        expected = np.interp(m[:, 0], pr[:, 0], pr[:, 1])
        np.testing.assert_allclose(m[:, 1] - r[:, 1], expected, rtol=0, atol=1e-9 * np.max(np.abs(expected)))
        late = m[:, 0] > m[0, 0] + 30  # after the running mean has settled
        # dynamic: no g (6 std here), no static weight; a 10 s running mean leaves a few % of a std
        assert abs(np.mean(m[late, 1])) < 0.1 * np.std(m[late, 1])
    key = ("sth", "model")
    spectra = [q for q in pubs if q.topic == T.SPECTRUM_TOPICS[key]]
    curves = [q for q in pubs if q.topic == T.CURVE_TOPICS[key]]
    bands = [q for q in pubs if q.topic == T.BAND_TOPICS[key]]
    assert len(spectra) == len(curves) >= 50 and len(bands) >= 40
    est = spectra[-1].value
    f, g, c = curves[-1].value
    ok = np.isfinite(est.magnitude)
    np.testing.assert_array_equal(f, est.freq_hz[ok])
    np.testing.assert_array_equal(g, est.magnitude[ok])
    np.testing.assert_array_equal(c, est.coherence[ok])
    assert bands[-1].stamp == spectra[-1].stamp
    for value, (_, lo, hi) in zip(bands[-1].value, T.BANDS_HZ.values(), strict=True):
        inside = ok & (est.freq_hz >= lo) & (est.freq_hz < hi)
        assert inside.sum() >= 3 and value == pytest.approx(np.mean(est.magnitude[inside]), rel=1e-12)


def test_a_varying_speed_moves_the_live_rear_road_by_distance(paper_model):
    """Wheelbase effect, speed at 10 Hz accelerating 4 -> 8 m/s, no rear stream: the live rear road is the
    front's profile a wheelbase of travel behind, so the predictions equal the batch engine driven by the
    exact rear z(x(t) - L) (closed-form distance) within the held speed's error, where one delay at the
    median speed is off by an order of magnitude more."""
    from moto_vib_ros.model.effects import WheelbaseDelay

    fs, L, v0, a = 500.0, 1.3, 4.0, 0.2
    t = np.arange(0.0, 20.0, 1 / fs)
    x = v0 * t + 0.5 * a * t**2

    def z(xq):  # SYNTHETIC profile over distance [m]
        return 1e-3 * np.sin(2 * np.pi * 0.9 * xq) + 3e-4 * np.sin(2 * np.pi * 2.7 * xq + 0.4)

    p = LivePipeline(model=paper_model.with_effects(WheelbaseDelay(L / 6.0, L)))
    p.secondary_absent()
    pubs = []
    for k in range(t.size):
        if k % 50 == 0:
            pubs += p.push(T.SPEED, t[k], v0 + a * t[k])
        pubs += p.push(T.ROAD_FRONT, t[k], float(z(x[k])))
    got = _values(pubs, T.PRED_SEAT_ACCEL)
    assert got.shape[0] == t.size
    ok = x - L > 0.5
    exact = simulate(p.ss, t, np.column_stack([z(x), z(x - L)]), outputs=["acc.seat"])["acc.seat"]
    one_delay = simulate(p.ss, t, np.column_stack([z(x), np.interp(t - L / np.median(v0 + a * t), t, z(x))]),
                         outputs=["acc.seat"])["acc.seat"]
    scale = np.max(np.abs(exact[ok]))
    err = np.max(np.abs(got[ok, 1] - exact[ok])) / scale
    err_one = np.max(np.abs(one_delay[ok] - exact[ok])) / scale
    assert err < 0.05 and err_one > 10 * err, (err, err_one)  # the held speed: ~2.5 mm over the delay


def test_diagnostics_say_how_the_model_is_stepped(paper_model):
    """/diagnostics names the stepping: the compiled loop when numba loads (installed here by the set-up),
    numpy's modal steps when it does not, the feedback sub-step loop for a model with element laws."""
    from moto_vib_ros.dynamics import compiled
    from moto_vib_ros.model.effects import AsymmetricDamping

    p = LivePipeline()
    assert p.diagnostics()["stepping"] == ("compiled" if compiled.numba_installed() else "numpy")
    assert p.diagnostics()["stepping"] == ("compiled" if p.stepper.compiled else "numpy")
    damper = AsymmetricDamping("rear_suspension", 2000.0, 6000.0)
    laws = LivePipeline(PipelineConfig(), paper_model.with_effects(damper))
    assert laws.diagnostics()["stepping"] == "feedback"
