"""Messages lost before the node took them, counted from the publishers' sequence numbers.

DDS numbers every sample a writer sends, 1, 2, 3, ... (rmw's ``publication_sequence_number``, which
rclpy's ``take_message`` returns in its message info). A reader whose history overflowed (KEEP_LAST
overwrites the oldest sample no one took) or a best-effort sample that never arrived leaves a gap:
the node counts it, so that for each input accepted + rejected + lost = sent. Plain Python; the node
feeds it. Sequence numbers are per writer, and the message info names no writer: while a topic has
more than one publisher its gaps are not counted (``uncounted`` says how many samples came then).
"""

from __future__ import annotations

from collections import Counter


class SequenceGaps:
    """Per topic: samples lost (sequence gaps), writer restarts, and samples taken while gaps could not be
    counted (several publishers, or no sequence number from the middleware)."""

    def __init__(self) -> None:
        self.lost: Counter[str] = Counter()
        self.restarts: Counter[str] = Counter()
        self.uncounted: Counter[str] = Counter()
        self._last: dict[str, int] = {}

    def observe(self, topic: str, sequence: int | None, publishers: int = 1) -> int:
        """Account one taken sample; returns how many were lost just before it."""
        if sequence is None or sequence <= 0 or publishers > 1:
            self.uncounted[topic] += 1
            self._last.pop(topic, None)  # the next sample starts a fresh count
            return 0
        last = self._last.get(topic)
        self._last[topic] = sequence
        if last is None:  # the first sample seen: what the writer sent before it is not ours to count
            return 0
        if sequence <= last:  # a new writer (the publisher restarted): its numbering starts again
            self.restarts[topic] += 1
            return 0
        gap = sequence - last - 1
        if gap:
            self.lost[topic] += gap
        return gap

    def as_dict(self, topic: str) -> dict[str, int]:
        """The counts /diagnostics shows for ``topic`` (only those that are not zero, ``lost`` always)."""
        out = {"lost": self.lost[topic]}
        if self.restarts[topic]:
            out["publisher_restarts"] = self.restarts[topic]
        if self.uncounted[topic]:
            out["lost_not_counted_for"] = self.uncounted[topic]
        return out
