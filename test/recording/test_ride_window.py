"""A part of a ride (``Ride.window``): every stream holds exactly its samples with ``lo <= t < hi``, stamps at
the edges included, and shares its arrays with the ride (an hour's part is no copy)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from moto_vib_ros.recording.dataset import load_bag

BAG = Path(__file__).resolve().parents[2] / "bags" / "iso8608_class_c"


@pytest.mark.parametrize("start,duration", [(0.0, 10.0), (12.5, None), (7.0, 0.01), (3.0, 1e6), ("a stamp", 2.0)])
def test_a_part_of_a_ride_holds_the_samples_of_its_span(start, duration):
    ride = load_bag(BAG)
    if start == "a stamp":  # a part starting on a sample's own stamp
        start = float(next(iter(ride.streams.values())).t[1000] - ride.start_s)
    part = ride.window(start, duration)
    lo = ride.start_s + start
    hi = np.inf if duration is None else lo + duration
    for topic, st in ride.streams.items():
        keep = (st.t >= lo) & (st.t < hi)
        if not keep.any():
            assert topic not in part.streams
            continue
        np.testing.assert_array_equal(part.streams[topic].t, st.t[keep])
        np.testing.assert_array_equal(part.streams[topic].v, st.v[keep])
        assert np.shares_memory(part.streams[topic].t, st.t)
    assert part.start_s == ride.start_s  # times still from the whole ride's start

