"""The Foxglove layout (``config/foxglove_layout.json``) for a node under a namespace.

The layout names the contract's topics as a node without a namespace publishes them. A node started
under ``__ns:=/bike1`` (or ``ros2 launch ... namespace:=bike1``) publishes them under ``/bike1``, so
every message path is moved there; ``/diagnostics`` and ``/clock`` stay global, as the node keeps them.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from moto_vib_ros import topics as T
from moto_vib_ros.model import package_share

__all__ = ["LAYOUT_PATH", "load_layout", "namespaced_layout", "valid_namespace"]

LAYOUT_PATH = package_share() / "config" / "foxglove_layout.json"
_NAMESPACE = re.compile(r"^/?([A-Za-z_][A-Za-z0-9_]*)(/[A-Za-z_][A-Za-z0-9_]*)*$")
_TOPICS = sorted({*T.INPUT_TYPES, *T.OUTPUT_TYPES}, key=len, reverse=True)  # longest first: /a/b before /a


def valid_namespace(text: str) -> bool:
    """Whether ``text`` is a ROS namespace (``/bike1``, ``fleet/bike1``)."""
    return bool(_NAMESPACE.match(text))


def _moved(value: str, namespace: str) -> str:
    for topic in _TOPICS:
        if value == topic or value.startswith((topic + ".", topic + "{")):  # a topic, or a message path on it
            return T.namespaced(namespace, topic) + value[len(topic):]
    return value


def namespaced_layout(layout: Any, namespace: str) -> Any:
    """``layout`` (parsed JSON) with every contract topic in its strings moved under ``namespace``."""
    if isinstance(layout, dict):
        return {k: namespaced_layout(v, namespace) for k, v in layout.items()}
    if isinstance(layout, list):
        return [namespaced_layout(v, namespace) for v in layout]
    if isinstance(layout, str):
        return _moved(layout, namespace)
    return layout


def load_layout(path: str | Path = LAYOUT_PATH) -> Any:
    return json.loads(Path(path).read_text())
