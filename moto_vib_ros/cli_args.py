"""Argument parsing for the command-line tools: one-line errors and numeric options checked on entry."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from typing import NoReturn


def one_line(message: object) -> str:
    """``message`` with line breaks and other control characters escaped (a file name may hold them), so
    that an error stays one line."""
    text = str(message)
    return text if text.isprintable() else "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def error_line(prog: str, message: object) -> str:
    """The one line ``PROG: error: MESSAGE`` every command ends a user error with."""
    return f"{prog}: error: {one_line(message)}"


class OneLineParser(argparse.ArgumentParser):
    """An error is one line, ``PROG: error: ...``, and exit status 2 (no usage block)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, error_line(self.prog.split()[0], f"{message} (see {self.prog} --help)") + "\n")


def number(kind: str, low: float | None = None, high: float | None = None, *, open_low: bool = False,
           integer: bool = False) -> Callable[[str], float]:
    """An argparse ``type`` for a finite number in a range (``kind`` says what it is, for the message)."""
    def parse(text: str) -> float:
        try:
            x = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"got {text!r}, expected {kind}") from None
        if not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"got {text!r}, expected {kind}, a finite number")
        if low is not None and (x < low or (open_low and x == low)):
            raise argparse.ArgumentTypeError(f"got {text!r}, expected {kind} {'>' if open_low else '>='} {low:g}")
        if high is not None and x > high:
            raise argparse.ArgumentTypeError(f"got {text!r}, expected {kind} <= {high:g}")
        return x
    parse.__name__ = kind  # argparse names the type in its messages
    return parse


POSITIVE = number("a positive number", 0.0, open_low=True)


def fail(prog: str, message: str) -> int:
    print(error_line(prog, message), file=sys.stderr)
    return 2
