"""Argument parsing for the command-line tools: one-line errors and numeric options checked on entry."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from typing import NoReturn


class OneLineParser(argparse.ArgumentParser):
    """An error is one line, ``PROG: error: ...``, and exit status 2 (no usage block)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog.split()[0]}: error: {message} (see {self.prog} --help)\n")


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
    print(f"{prog}: error: {message}", file=sys.stderr)
    return 2
