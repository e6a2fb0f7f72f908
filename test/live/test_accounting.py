"""Messages lost before the node took them, from DDS publication sequence numbers (no ROS needed)."""

from __future__ import annotations

import numpy as np

from moto_vib_ros.live.accounting import SequenceGaps
from moto_vib_ros.live.health import OK, WARN, StreamHealth


def test_gaps_restarts_and_several_writers():
    rng = np.random.default_rng(5)
    sent = np.arange(1, 5001)
    taken = np.sort(rng.choice(sent, 1800, replace=False))  # what a reader whose history overflowed kept
    taken = np.concatenate([[1], taken[taken > 1]])
    g = SequenceGaps()
    assert sum(g.observe("/road/front", int(s)) for s in taken) == taken[-1] - taken.size
    assert g.lost["/road/front"] == taken[-1] - taken.size and taken.size + g.lost["/road/front"] == taken[-1]
    # the publisher restarts: its numbering starts again, nothing is counted lost for the jump back
    assert g.observe("/road/front", 1) == 0 and g.observe("/road/front", 3) == 1
    assert g.as_dict("/road/front") == {"lost": taken[-1] - taken.size + 1, "publisher_restarts": 1}
    # two writers on one topic interleave their numbers: not counted, and said so
    for s in (10, 4, 11, 5):
        assert g.observe("/imu/seat", s, publishers=2) == 0
    assert g.observe("/imu/seat", None) == 0  # a middleware without sequence numbers
    assert g.as_dict("/imu/seat") == {"lost": 0, "lost_not_counted_for": 5}
    # the first sample seen starts the count (a writer that ran before the node is not a loss)
    assert g.observe("/seat/force", 123456) == 0 and g.lost["/seat/force"] == 0


def test_lost_samples_warn_for_the_window_then_clear():
    h = StreamHealth(window_s=10.0)
    s = {"/road/front": {"rejected": {}, "events": {}}}
    assert h.update(0.0, s, {}, {}, "/road/front", {"/road/front": 0})["/road/front"].level == OK
    w = h.update(1.0, s, {}, {}, "/road/front", {"/road/front": 7})["/road/front"]
    assert w.level == WARN and "7 lost before the node took them" in w.message
    assert h.update(5.0, s, {}, {}, "/road/front", {"/road/front": 7})["/road/front"].level == WARN
    assert h.update(12.0, s, {}, {}, "/road/front", {"/road/front": 7})["/road/front"].level == OK
