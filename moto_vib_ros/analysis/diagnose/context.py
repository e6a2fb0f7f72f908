"""The fit context of a model (its predictions on the ride and their cost) and a fitted candidate
(:class:`Fit`), which every candidate source (:mod:`.kinds`) and refinement works in."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from moto_vib_ros.analysis.diagnose.residuals import Predictions, RideData, Scorer, Split, measured, predict
from moto_vib_ros.analysis.diagnose.result import effect_parameters
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import Effect

__all__ = ["Context", "Fit"]


@dataclass
class Fit:
    """A candidate effect fitted on the training part, with its cost there."""

    effect: Effect
    cost_fit: float  # on the fit span of the training part
    equivalent: tuple[Effect, ...] = ()  # other forms of the same effect that fit as well (the same in the band)

    def same_in_band(self) -> list[dict[str, Any]]:
        """:attr:`equivalent` as a round's ``alternatives`` entries."""
        return [{"name": e.name, "parameters": effect_parameters(e), "same_in_band": True} for e in self.equivalent]


@dataclass
class Context:
    """A model on the ride: its predictions on the whole grid and the measurements they are compared with."""

    model: Model
    data: RideData
    split: Split
    scorer: Scorer
    meas: dict[str, np.ndarray]
    pred: Predictions  # of the current model on the whole grid

    def cost_of(self, model: Model, span: slice | None = None) -> float:
        span = span or self.split.fit
        stop = span.stop
        return self.scorer.cost(measured(model, self.data, stop), predict(model, self.data, stop), span)

    @functools.cached_property
    def fit_cost(self) -> float:
        """The current model's cost over all comparisons on the fit span (what a candidate must beat)."""
        return self.scorer.cost(self.meas, self.pred, self.split.fit)

    @property
    def fit_stop(self) -> int:
        return self.split.fit.stop
