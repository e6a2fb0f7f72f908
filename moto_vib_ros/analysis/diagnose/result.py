"""The result of one diagnosis, assembled once: what :func:`~.selection.diagnose` returns and what the
report writes (``diagnosis.json``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from moto_vib_ros.analysis.diagnose.classify import ResidualStats
from moto_vib_ros.analysis.diagnose.settings import BAND_HZ
from moto_vib_ros.analysis.diagnose.stationarity import Stationarity
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import Effect

if TYPE_CHECKING:
    from moto_vib_ros.analysis.diagnose.context import Context
    from moto_vib_ros.analysis.diagnose.tracks import ParameterTrack


def effect_parameters(e: Effect) -> dict[str, Any]:
    """An effect's fields for the report (floats to 6 decimals)."""
    return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in e.parameters().items()}


@dataclass
class Round:
    """One effect added by forward selection, with the figures that admitted it."""

    effect: Effect
    error_before: dict[str, Any]
    error_after: dict[str, Any]
    holdout_cost_before: float
    holdout_cost_after: float
    bic_before: float
    bic_after: float
    candidates: list[dict[str, Any]] = field(default_factory=list)
    intervals: dict[str, list[float]] = field(default_factory=dict)  # 95 % interval per fitted parameter
    alternatives: list[dict[str, Any]] = field(default_factory=list)  # equally good on the held-out part
    from_s: float | None = None  # the part of the ride it acts on (a regime of several; None: from the start)
    until_s: float | None = None

    def to_dict(self) -> dict[str, Any]:
        timing = {k: round(v, 2) for k, v in (("from_s", self.from_s), ("until_s", self.until_s)) if v is not None}
        return {"name": self.effect.name, "target": self.effect.target, "parameters": effect_parameters(self.effect),
                **timing, "intervals": self.intervals,
                "error_before": self.error_before, "error_after": self.error_after,
                "holdout_cost_before": round(self.holdout_cost_before, 6),
                "holdout_cost_after": round(self.holdout_cost_after, 6),
                "bic_before": round(self.bic_before, 2), "bic_after": round(self.bic_after, 2),
                "candidates": self.candidates, "alternatives": self.alternatives}


@dataclass
class DiagnosisResult:
    """Everything one diagnosis found; :meth:`to_dict` is the ``diagnosis.json`` content."""

    bag: str
    synthetic: bool
    model_in: Model
    final_model: Model
    analysis_rate_hz: float
    split: dict[str, float]
    rounds: list[Round]
    error_before: dict[str, Any]
    error_after: dict[str, Any]
    stats_before: dict[str, ResidualStats]
    stats_after: dict[str, ResidualStats]
    verdict: str
    base_ctx: Context  # the model given on the ride's grid: its predictions and the measurements they meet
    final_ctx: Context  # ... and the final model
    measured_curves: dict[str, Any] = field(default_factory=dict)  # STH/AM/DPMI as the final model's sensors see
    segments: dict[str, Any] = field(default_factory=dict)  # the ride's time lines, when its stamps jump
    residual_location: list[dict[str, Any]] = field(default_factory=list)  # what is left, where (not explained)
    not_reported: list[dict[str, Any]] = field(default_factory=list)  # candidates refused, and why
    stationarity: dict[str, Stationarity] = field(default_factory=dict)  # "before", "after": the residual's changes
    tracks: list[ParameterTrack] = field(default_factory=list)  # each found parameter over windows of the ride
    regimes: dict[str, Any] | None = None  # the parts diagnosed apart (:mod:`.by_regime`), when the ride has several

    @property
    def effects(self) -> list[dict[str, Any]]:
        return [r.to_dict() for r in self.rounds]

    def to_dict(self, model_in: str | None = None, model_out: str | None = None,
                figures: list[str] | None = None) -> dict[str, Any]:
        """``model_in``: how the input model was named (its file); ``model_out``: where the augmented one went."""
        return {
            "bag": self.bag, "synthetic": self.synthetic, "model_in": model_in or self.model_in.name,
            "analysis_rate_hz": self.analysis_rate_hz, "band_hz": list(BAND_HZ), "split": self.split,
            "effects": self.effects, "error_before": self.error_before, "error_after": self.error_after,
            "residual_class": {"before": {p: s.residual_class for p, s in self.stats_before.items()},
                               "after": {p: s.residual_class for p, s in self.stats_after.items()}},
            "residual_statistics": {"before": {p: s.to_dict() for p, s in self.stats_before.items()},
                                    "after": {p: s.to_dict() for p, s in self.stats_after.items()}},
            "verdict": self.verdict, "unexplained_residual": self.residual_location,
            "not_reported": self.not_reported, "model": model_out, "figures": figures or [],
            "stationarity": {k: v.to_dict() for k, v in self.stationarity.items()},
            "tracks": [tr.to_dict() for tr in self.tracks],
            **({"regimes": self.regimes} if self.regimes is not None else {}),
            **self.segments,
        }
