"""The last check of a diagnosis: never an accepted set of effects worse than the model given."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from moto_vib_ros.analysis.diagnose.fitters import Context
from moto_vib_ros.model import Model

if TYPE_CHECKING:
    from moto_vib_ros.analysis.diagnose.judging import Judging
    from moto_vib_ros.analysis.diagnose.result import Round

__all__ = ["without_worse"]


def without_worse(diag: Judging, base_ctx: Context, model: Model, ctx: Context, rounds: list[Round]
                  ) -> tuple[Model, Context]:
    """The accepted set without its last-added effects, one at a time, until no comparison's held-out error is
    worse than with the model given beyond its noise band (:meth:`~.judging.Judging.made_worse`); each one
    removed goes to ``not_reported`` saying so."""
    n0 = len(diag.base_model.effects)
    while rounds and (worse := diag.made_worse(base_ctx, ctx)):
        last = rounds.pop()
        diag._reject(last.effect, f"the accepted set leaves {', '.join(worse)} worse on the held-out part than "
                     "the model given, beyond the noise of its 3 s blocks: the last one added is taken out")
        model = replace(model, effects=model.effects[:n0] + tuple(e for e in model.effects[n0:]
                                                                  if e.label != last.effect.label))
        ctx = diag.context(model)
    return model, ctx
