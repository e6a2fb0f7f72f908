"""Progress bars on stderr that appear only once work has started, so an early error is a line of its own."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any

_READING = ContextVar("moto_vib_reading_progress", default=False)
READ_STEP = 5000  # messages between updates of a bag-reading bar


class LazyBar:
    """A tqdm bar made at the first :meth:`update`; a context manager that always closes it."""

    def __init__(self, enabled: bool = True, **tqdm_kwargs: Any) -> None:
        self.enabled = enabled
        self.kwargs = {"file": sys.stderr, "disable": None, **tqdm_kwargs}  # None: drawn on a terminal only
        self._bar: Any = None

    def update(self, n: int = 1, postfix: str | None = None) -> None:
        if not self.enabled:
            return
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(**self.kwargs)
        if postfix is not None:
            self._bar.set_postfix_str(postfix)
        self._bar.update(n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> LazyBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@contextmanager
def reading_progress(enabled: bool = True) -> Iterator[None]:
    """Within this block, every bag read shows a bar with its message total (on a terminal only)."""
    token = _READING.set(enabled)
    try:
        yield
    finally:
        _READING.reset(token)


def reading_bar(total: int, desc: str) -> LazyBar:
    """A bag-reading bar if :func:`reading_progress` is on; disabled when stderr is not a terminal."""
    return LazyBar(_READING.get() and total > 5 * READ_STEP, total=total, desc=desc, unit="msg",
                   unit_scale=True, disable=None, leave=False)
