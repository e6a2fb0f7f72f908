"""The live block path (every waiting driving sample stepped at once) against the sample-by-sample path
and against independent references: the batch engine, and exact interval averages of a ramp."""

from __future__ import annotations

import math

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.dynamics.simulate import simulate
from moto_vib_ros.live.pipeline import LivePipeline, PipelineConfig
from moto_vib_ros.live.publications import Publication, PublicationBlock
from moto_vib_ros.live.running_spectra import GridResampler


def _expand(pubs):
    for p in pubs:
        if isinstance(p, PublicationBlock):
            yield from (Publication(p.topic, s, p.kind, v) for s, v in zip(p.stamps.tolist(), p.values.tolist(),
                                                                               strict=True))
        else:
            yield p


def _run(events, cfg, blocks: bool, seed: int = 0):
    """Feed events in order; with ``blocks``, runs of the driving topic go in as blocks of 1-150 samples."""
    rng = np.random.default_rng(seed)
    p, out, i = LivePipeline(cfg), [], 0
    while i < len(events):
        topic = events[i][0]
        if blocks and topic == p.primary_topic:
            j, end = i, i + int(rng.integers(1, 150))
            while j < len(events) and j < end and events[j][0] == topic:
                j += 1
            out += list(_expand(p.push_block(topic, [e[1] for e in events[i:j]], [e[2] for e in events[i:j]])))
            i = j
        else:
            out += p.push(*events[i])
            i += 1
    return out, p


def _by_topic(pubs):
    g: dict[str, list] = {}
    for q in pubs:
        g.setdefault(q.topic, []).append(q)
    return g


def _events(mode: str, n: int = 14000, seed: int = 5):
    """SYNTHETIC 5 kHz driving stream with wall-clock jitter (integer-ns stamps, as ROS stamps are), a
    NaN, a gap, a looped-back stretch; measured streams at 1 kHz; a 1 kHz rear stream in road mode."""
    rng = np.random.default_rng(seed)
    t = 1000.0 + np.cumsum(2e-4 * rng.uniform(0.9, 1.1, n))
    t[7000:] += 0.8  # a gap: integration restarts
    t[10500:] -= 2.0  # stamps jump back (a looped replay): everything resets
    t = np.round(t * 1e9) / 1e9
    drive = 1e-3 * np.sin(2 * np.pi * 3 * t) + 1e-4 * rng.standard_normal(n)
    primary = {"road": T.ROAD_FRONT, "imu_seat": T.IMU_SEAT}[mode]
    g = 9.81
    ev = []
    for k in range(n):
        v = drive[k] if mode == "road" else g + 300 * drive[k]
        ev.append((primary, float(t[k]), math.nan if k == 4000 else float(v)))
        if mode == "road" and k % 5 == 0 and k < 6000:  # a rear stream that stops: sync timeout, then stale
            ev.append((T.ROAD_REAR, float(t[k]) - 1e-5, float(drive[k]) * 0.9))
        if k % 5 == 2:
            ev.append((T.IMU_HEAD, float(t[k]) + 3e-5, g + 0.3 * math.sin(2 * math.pi * 3 * t[k])))
        if k % 5 == 3:
            ev.append((T.SEAT_FORCE, float(t[k]) + 1e-5, 700 + 30 * math.sin(2 * math.pi * 3 * t[k])))
    return ev


@pytest.mark.parametrize(("mode", "decimation"), [("road", 1), ("road", 3), ("imu_seat", 1)])
def test_block_path_publishes_what_the_sample_path_does(mode, decimation):
    cfg = PipelineConfig(mode=mode, publish_decimation=decimation)
    events = _events(mode)
    one, p1 = _run(events, cfg, blocks=False)
    blk, p2 = _run(events, cfg, blocks=True)
    a, b = _by_topic(one), _by_topic(blk)
    per_sample = [T.PRED_SEAT_ACCEL, T.PRED_HEAD_ACCEL, T.PRED_SEAT_FORCE, T.RESID_HEAD_ACCEL, T.MEAS_HEAD_ACCEL,
                  T.RESID_SEAT_FORCE, T.MEAS_SEAT_FORCE]
    for topic in per_sample:
        sa = np.array([(q.stamp, q.value) for q in a.get(topic, [])])
        sb = np.array([(q.stamp, q.value) for q in b.get(topic, [])])
        assert sa.shape == sb.shape and sa.shape[0] > 1000, topic
        np.testing.assert_array_equal(sa[:, 0], sb[:, 0])
        np.testing.assert_allclose(sb[:, 1], sa[:, 1], rtol=0, atol=1e-9 * np.abs(sa[:, 1]).max(), err_msg=topic)
    assert p1.counters == p2.counters
    assert p1.counters["gap_restarts"] >= 1 and p1.counters["resets"] == 1
    assert p1.diagnostics()["streams"] == p2.diagnostics()["streams"]
    for side in ("measured", "predicted"):
        e1, e2 = p1.exposure[side], p2.exposure[side]
        e1.flush()
        e2.flush()
        for q in ("duration", "energy", "dose4", "mtvv", "peak"):
            assert getattr(e2, q) == pytest.approx(getattr(e1, q), rel=1e-9, abs=1e-15), (side, q)
    for e1, e2 in zip(p1.spectra.estimators, p2.spectra.estimators, strict=True):
        e1.flush()
        e2.flush()
        r1, r2 = e1.est.estimate(), e2.est.estimate()
        assert (r1 is None) == (r2 is None)
        if r1 is not None:
            np.testing.assert_allclose(r2.magnitude, r1.magnitude, rtol=1e-8, equal_nan=True)
    # exposure comes at the block's end: as many publications, each at most one block later
    topic = T.EXPOSURE_TOPICS["predicted" if mode == "road" else "measured"]
    ta, tb = np.array([q.stamp for q in a[topic]]), np.array([q.stamp for q in b[topic]])
    assert ta.size == tb.size >= 3 and np.all((tb >= ta) & (tb - ta < 150 * 2.2e-4))


def test_block_predictions_equal_the_batch_engine(paper_model):
    """Front only at 5 kHz with jitter, in blocks: the predictions equal simulate() on the same stamps."""
    rng = np.random.default_rng(8)
    n = 6000
    t = np.round((50.0 + np.cumsum(2e-4 * rng.uniform(0.8, 1.2, n))) * 1e9) / 1e9
    road = np.cumsum(rng.standard_normal(n)) * 2e-6
    p = LivePipeline()
    p.secondary_absent()
    pubs = []
    for k in range(0, n, 64):
        pubs += list(_expand(p.push_block(T.ROAD_FRONT, t[k : k + 64].tolist(), road[k : k + 64].tolist())))
    head = np.array([q.value for q in pubs if q.topic == T.PRED_HEAD_ACCEL])
    ref = simulate(p.ss, t, np.column_stack([road, road]), outputs=["acc.head"])["acc.head"]
    assert head.size == n
    assert np.max(np.abs(head - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_block_of_bad_samples_is_gated_like_single_ones():
    """NaN, inf, out-of-range, duplicate and out-of-order samples inside a block are rejected and counted,
    never published, and the good ones around them are."""
    p = LivePipeline()
    p.secondary_absent()
    t = list(10.0 + np.arange(200) / 1000.0)
    v = [1e-3] * 200
    v[10], v[20], v[30] = math.nan, math.inf, 15.0
    t[40] = t[39]
    t[50] = t[48]
    pubs = list(_expand(p.push_block(T.ROAD_FRONT, t, v)))
    rejected = p.diagnostics()["streams"][T.ROAD_FRONT]["rejected"]
    assert rejected == {"non_finite": 2, "out_of_range": 1, "duplicate_stamp": 1, "out_of_order": 1}
    seat = [q for q in pubs if q.topic == T.PRED_SEAT_ACCEL]
    assert len(seat) == 195 and all(math.isfinite(q.value) for q in seat)


def test_grid_resampler_gives_exact_averages_of_a_ramp():
    """A ramp v = a t + b sampled at jittered stamps: its average over ((k-1)h, kh] is a (k - 1/2) h + b."""
    rng = np.random.default_rng(2)
    t = 20.0 + np.cumsum(rng.uniform(1e-4, 3e-4, 20000))
    v = 3.0 * t - 40.0
    r = GridResampler(200.0)
    out = [s for ti, vi in zip(t.tolist(), v.tolist(), strict=True) for s in r.push(ti, vi)]
    ks = np.array([s[0] for s in out])
    avg = np.array([s[1] for s in out])
    np.testing.assert_array_equal(np.diff(ks), 1)
    np.testing.assert_allclose(avg[1:], 3.0 * (ks[1:] - 0.5) / 200.0 - 40.0, rtol=0, atol=1e-9)
