"""The values a diagnosis passes from stage to stage (see :mod:`moto_vib_ros.analysis.diagnose`)."""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from moto_vib_ros.analysis.diagnose.classify import ResidualStats
from moto_vib_ros.analysis.diagnose.context import Context, Fit
from moto_vib_ros.analysis.diagnose.dictionary import ElementResponses, StructuralResponses
from moto_vib_ros.analysis.diagnose.refinement import Intervals
from moto_vib_ros.analysis.diagnose.result import Round
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import Effect

__all__ = ["Characterisation", "Checked", "Choice", "Judgement", "Proposal"]


@dataclass(frozen=True)
class Characterisation:
    """What one model's residual is like: each path's statistics and class, and the first-order responses
    (element and structural dictionaries) they were judged with, which the candidate sources reuse."""

    stats: dict[str, ResidualStats]  # path name ("road_to_seat", ...) -> its residual statistics
    elements: tuple[ElementResponses, ...]
    structural_parts: tuple[Callable[[], list[StructuralResponses]], ...] = ()  # per path, built when asked

    def statistics_only(self) -> Characterisation:
        """The statistics without the dictionaries (what the report keeps: an hour's responses are 100s of MB)."""
        return Characterisation(self.stats, ())

    @functools.cached_property
    def structural(self) -> tuple[StructuralResponses, ...]:
        """The structural dictionaries, built when first asked for: a residual left to noise needs none."""
        return tuple(sr for part in self.structural_parts for sr in part())

    @property
    def noise_only(self) -> bool:
        """Every path's residual is what the sensors' noise alone leaves."""
        return all(s.residual_class == "noise" for s in self.stats.values())


@dataclass(frozen=True)
class Proposal:
    """What a candidate source is given: the current model's context and characterisation, the fits the
    sources before it proposed (an element screening must beat them), and the progress callback."""

    ctx: Context
    characterisation: Characterisation
    found: tuple[Fit, ...]
    progress: Callable[[str], None]


@dataclass(frozen=True)
class Checked:
    """A candidate that passed every check of a round (resolved, significant, never worse), with the
    figures the round's choice between such candidates compares."""

    effect: Effect  # as corrected for input noise
    intervals: Intervals
    # the model with it (and the earlier effects as refitted with it); not its context, whose predictions
    # of an hour's ride are hundreds of MB per candidate: the round's choice evaluates its own again
    model: Model
    holdout_cost: float
    # its held-out cost per 3 s block above its own noise-only cost: what the choice between candidates compares
    excess_blocks: np.ndarray


@dataclass(frozen=True)
class Judgement:
    """One candidate judged: :attr:`checked` when it passed, else the reason it is not reported."""

    candidate: Effect
    checked: Checked | None
    reason: str = ""

    @property
    def accepted(self) -> bool:
        return self.checked is not None


@dataclass(frozen=True)
class Choice:
    """A round's choice: the effect added, with the figures that admitted it, and the model with it."""

    round: Round
    ctx: Context
