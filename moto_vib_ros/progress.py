"""Progress bars on stderr that appear only once work has started, so an early error is a line of its own."""

from __future__ import annotations

import sys
from typing import Any


class LazyBar:
    """A tqdm bar made at the first :meth:`update`; a context manager that always closes it."""

    def __init__(self, enabled: bool = True, **tqdm_kwargs: Any) -> None:
        self.enabled = enabled
        self.kwargs = {"file": sys.stderr, **tqdm_kwargs}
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
