"""What the live pipeline hands its node to publish: one message, or one topic's messages for many stamps."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

__all__ = ["Publication", "PublicationBlock"]


class Publication(NamedTuple):
    """One message to publish: ``kind`` is 'accel' | 'force' | 'vector3' | 'point' | 'spectrum' | 'curve'.

    A named tuple: three or more are made per input sample (a frozen dataclass costs 5x to build)."""

    topic: str
    stamp: float
    kind: str
    value: Any


class PublicationBlock(NamedTuple):
    """One message per stamp on one topic, from :meth:`LivePipeline.push_block`; kind 'accel' | 'force'."""

    topic: str
    stamps: np.ndarray
    kind: str
    values: np.ndarray
