"""Outputs written whole or not at all, and never by two runs at once.

* :func:`output_folder` - a command's results go into a hidden staging folder inside ``--out``; once
  every file is written they are moved into place with ``os.replace`` (each file atomic). An advisory
  lock (``flock`` on ``OUT/.moto-vib.lock``) is held for the whole run: a second run into the same
  folder is refused with one line instead of mixing its files with the first's.
* :func:`new_folder` - a folder that must not exist yet (``export``): written beside it under a hidden
  name and renamed into place at the end, so a failed run leaves nothing that looks like a result.
* :func:`write_text_atomic` - one file through a temporary name and ``os.replace``.
* :func:`json_text` - strict JSON: a non-finite number is ``null``, never ``Infinity``.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from moto_vib_ros.errors import MotoVibError

__all__ = ["LOCK_NAME", "LockHeld", "OutputError", "hold_lock", "json_text", "new_folder", "output_folder",
           "write_text_atomic"]

LOCK_NAME = ".moto-vib.lock"


class OutputError(MotoVibError):
    """An output place that cannot be used (busy, not a folder, not empty), naming it."""


class LockHeld(Exception):  # noqa: N818 - a state, not a fault: each caller says it in its own words
    """A lock another live process holds; ``holder`` is what that process wrote into the lock file."""

    def __init__(self, holder: str) -> None:
        super().__init__(holder)
        self.holder = holder


def hold_lock(path: Path, tag: str) -> int:
    """An exclusive ``flock`` on ``path`` (created if needed), held through the returned descriptor and
    freed by the kernel when the holder dies, even by SIGKILL; ``tag`` is written into it for whoever is
    refused. :class:`LockHeld` when a live process holds it."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.pread(fd, 64, 0).decode(errors="replace").strip()
        os.close(fd)
        raise LockHeld(holder) from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, tag.encode(), 0)
    return fd


def _lock(folder: Path) -> int:
    """An exclusive lock on ``folder`` held through the returned descriptor; refused when another run holds it."""
    try:
        return hold_lock(folder / LOCK_NAME, str(os.getpid()))
    except LockHeld as held:
        raise OutputError(f"{folder}: another moto-vib run (pid {held.holder or 'unknown'}) is writing there; "
                          "expected a folder no other run is writing to (wait for it, or choose another --out)"
                          ) from None


def _move_into(stage: Path, out: Path) -> None:
    for src in sorted(stage.rglob("*")):
        if src.is_dir():
            continue
        dst = out / src.relative_to(stage)
        dst.parent.mkdir(parents=True, exist_ok=True)
        os.replace(src, dst)


@contextmanager
def output_folder(out: str | Path) -> Iterator[Path]:
    """Yield a staging folder for a run's outputs into ``out`` (created if needed); move them in at the end.

    Examples
    --------
    >>> with output_folder(tmp / "run") as stage:          # doctest: +SKIP
    ...     (stage / "result.json").write_text("{}")
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: is a file; expected a folder for the outputs")
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    fd = _lock(out)
    try:
        for stale in out.glob(".staging-*"):  # left by a run that was killed; the lock says none is alive
            shutil.rmtree(stale, ignore_errors=True)
        stage = Path(tempfile.mkdtemp(prefix=".staging-", dir=out))
        try:
            yield stage
            _move_into(stage, out)
        finally:
            shutil.rmtree(stage, ignore_errors=True)
    except BaseException:
        if created:  # a run that failed leaves no folder it made
            (out / LOCK_NAME).unlink(missing_ok=True)
            try:
                out.rmdir()
            except OSError:
                pass
        raise
    finally:
        os.close(fd)  # releases the lock


@contextmanager
def new_folder(out: str | Path) -> Iterator[Path]:
    """Yield a hidden staging folder beside ``out`` and rename it to ``out`` at the end; ``out`` must be
    absent or an empty folder, and is never overwritten."""
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise OutputError(f"{out}: exists and is not an empty folder; expected a new folder (nothing was overwritten)")
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.staging-", dir=out.parent))
    try:
        yield stage
        if out.is_dir():
            out.rmdir()  # empty (checked); a run that filled it meanwhile makes this fail, not overwrite
        os.rename(stage, out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file beside it and ``os.replace``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _finite(obj: object) -> object:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if hasattr(obj, "dtype") and hasattr(obj, "tolist"):  # a numpy scalar or array
        return _finite(obj.tolist())
    return obj


def json_text(doc: object) -> str:
    """``doc`` as strict JSON (RFC 8259): a non-finite number (a time that is never reached) is ``null``."""
    return json.dumps(_finite(doc), indent=2, allow_nan=False)
