"""What the diagnosis knows of one kind of effect, beside its physics (the effect's class in
:mod:`moto_vib_ros.model.effects`): how a fitter scales its parameters, when the data cannot resolve it,
and where its candidates come from (fitted directly, or screened to first order and the best refined)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from moto_vib_ros.model.effects import Effect

if TYPE_CHECKING:
    from moto_vib_ros.analysis.diagnose.context import Context, Fit
    from moto_vib_ros.analysis.diagnose.dictionary import ElementResponses, StructuralResponses
    from moto_vib_ros.analysis.diagnose.first_order import FirstOrder
    from moto_vib_ros.analysis.diagnose.stages import Proposal

__all__ = ["Hint", "Kind", "NullContrast", "Screen"]


@dataclass(frozen=True)
class Hint:
    """How a fitter varies one parameter: in log space (a positive scale or length), or scaled by its value
    and at least ``scale`` (in the parameter's unit), so every fit variable is of order 1."""

    log: bool = False
    scale: float = 1.0


@dataclass(frozen=True)
class NullContrast:
    """A linear combination of the fitted parameters whose ``null`` value means "no such effect", beyond each
    parameter's own null value (equal compression and rebound damping)."""

    coefficients: Mapping[str, float]
    null: float
    meaning: str


# ``screen(ctx, regress, responses) -> [(predicted fit cost, effect)]``: first-order candidates of one kind
# from one dictionary entry (an element's Born responses, or a node's or a pair's)
Screen = Callable[["Context", "FirstOrder", "ElementResponses | StructuralResponses"], list[tuple[float, Effect]]]


def _neutral_reason(effect: Effect, band_hz: tuple[float, float]) -> str | None:
    return None


def _resolved(effect: Effect, sample_period_s: Mapping[str, float]) -> bool:
    return False


def _same(effect: Effect) -> Effect:
    return effect


def _taken(effect: Effect, fitted: Effect, speed_m_s: float | None) -> Effect:
    return fitted


def _none_derived(effect: Effect, intervals: Mapping[str, Sequence[float]], speed_m_s: float | None
                  ) -> dict[str, list[float]]:
    return {}


@dataclass(frozen=True)
class Kind:
    """One kind of effect as the diagnosis sees it.

    ``family`` names the candidate source that asks for it (:data:`~.sources.SOURCES`). A kind is either
    fitted directly (``propose``: a proposal in, its fits out) or screened (``screen`` over the dictionary
    entries of ``screens``: ``"element"``, ``"pair"`` or ``"mass"``), the family refining the best. Every
    hook has a neutral default; a kind overrides what its physics needs. ``hints`` are the fit variables'
    scales (a parameter without one is scaled by its value, at least 1).
    """

    effect: type[Effect]
    family: str
    hints: Mapping[str, Hint] = field(default_factory=dict)
    null_contrasts: tuple[NullContrast, ...] = ()
    propose: Callable[[Proposal], list[Fit]] | None = None
    screens: str | None = None
    screen: Screen | None = None
    ranked_apart: bool = False  # its screened candidates ranked beside the family's others, not among them
    proposed_by: str | None = None  # the kind whose search also proposes this one (a clock beside an offset)
    # why a band cannot tell the effect from a simpler one (None when it can)
    outside_band: Callable[[Effect, tuple[float, float]], str | None] = _neutral_reason
    # whether streams of these sample periods [s] (by topic) cannot resolve it
    below_resolution: Callable[[Effect, Mapping[str, float]], bool] = _resolved
    # the effect as a fitter varies it (parameters derived from fitted ones left out), and back
    fitted_form: Callable[[Effect], Effect] = _same
    with_fitted: Callable[[Effect, Effect, float | None], Effect] = _taken
    derived_intervals: Callable[[Effect, Mapping[str, Sequence[float]], float | None],
                                dict[str, list[float]]] = _none_derived
    # an effect's own fit space, ``(effect, t_ref) -> (z0, build)``, where scaling each parameter is not enough
    fit_space: Callable[[Effect, float], tuple[np.ndarray, Callable[[np.ndarray], Effect]]] | None = None
    # d(phase)/d(frequency) [rad/Hz] at a fixed phase at ``t_ref`` (a phase referred to stamp 0)
    phase_per_freq: Callable[[Effect, float], float] | None = None

    @property
    def name(self) -> str:
        return self.effect.name

    def hint(self, parameter: str) -> Hint:
        return self.hints.get(parameter, Hint())

    def reduced(self, effect: Effect, keep: Sequence[str]) -> Effect:
        """The effect with only the parameters in ``keep`` (a kind whose parts may be left out)."""
        if not effect.OPTIONAL_PARTS:
            raise TypeError(f"{effect.name} has no optional parameters")
        return replace(effect, **{k: None for k in effect.PARAMETERS if k not in keep})  # type: ignore[arg-type]
