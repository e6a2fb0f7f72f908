"""Strict keys in model files: an unknown key is refused, naming it and the nearest known one."""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping
from typing import Any


def did_you_mean(key: Any, known: Iterable[str]) -> str:
    """`` (did you mean 'damping'?)`` for a near miss (spelling or letter case), else ``''``."""
    options = list(known)
    same = [k for k in options if k.lower() == str(key).lower()]
    close = same or difflib.get_close_matches(str(key), options, n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def unknown_key(mapping: Mapping[str, Any], known: Iterable[str]) -> str | None:
    """The first key of ``mapping`` that is not in ``known`` (None when all are known)."""
    allowed = set(known)
    return next((k for k in mapping if k not in allowed), None)
