"""The package's one error root.

Every error that a bad input or a state a command cannot go on from raises is a :class:`MotoVibError`,
one line naming what is wrong and what was expected; the CLI reports exactly these (exit status 2), so
anything else, a bug, reaches the user and the tests as a traceback. Each package keeps its own
subclasses (``BagError``, ``LabImportError``, ``ModelConfigError``, ...). They are ``ValueError``s, so
code that catches ``ValueError`` around the library keeps working.
"""

from __future__ import annotations

__all__ = ["MotoVibError", "UnknownNameError"]


class MotoVibError(ValueError):
    """A user error: bad input, named with what was expected."""


class UnknownNameError(MotoVibError, KeyError):
    """A name (node, element, output, stream, parameter) the model or ride does not have."""

    def __str__(self) -> str:  # the message as written, not KeyError's quoted repr
        return str(self.args[0]) if self.args else ""
