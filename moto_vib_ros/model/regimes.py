"""A model whose effects change during a ride, as the time-invariant models between the changes.

An effect with ``from_s`` and/or ``until_s`` (:class:`~moto_vib_ros.model.netlist.TimedEffect`) acts on that
part of the ride only, in seconds from the ride's first sample: a rider who changes posture, a passenger
who gets off, a tyre changed at a stop. :func:`regimes` cuts the ride at every such moment, and each
:class:`Regime` holds the model of its part with those effects as ordinary ones. Every realisation runs
the parts in turn: ``simulate`` and ``diagnose`` integrate them one after the other, ``validate`` scores
each part against its model, and the node switches models as the ride's time passes.

A change keeps the body's state: positions and velocities are continuous through it, and only the laws
that act on them change. So only effects of the body (its netlist, element laws and sources) may be timed,
and none that adds a node (the state before is then the state after). A sensor or input effect acts on
a whole ride.

>>> from moto_vib_ros.model import load_model
>>> from moto_vib_ros.model.effects import ElementChange
>>> m = load_model()
>>> m = replace(m, timed=(TimedEffect(ElementChange("buttocks", stiffness_factor=0.6), from_s=55.0),))
>>> [(r.start_s, len(r.model.effects)) for r in regimes(m)]
[(0.0, 0), (55.0, 1)]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.model.effects import Stage, repeated_once
from moto_vib_ros.model.netlist import Model, TimedEffect

__all__ = ["TIMED_STAGES", "Regime", "RegimeError", "TimedEffect", "check_timed", "regime_starts", "regimes",
           "require_one_regime"]

TIMED_STAGES = (Stage.LINEAR, Stage.ELEMENT, Stage.SOURCE)  # the body's effects


class RegimeError(MotoVibError):
    """A timed effect that cannot be realised, or a time-varying model where one regime is needed."""


@dataclass(frozen=True)
class Regime:
    """One part of a ride, ``start_s`` to ``end_s`` [s after its first sample], and the model that holds there."""

    start_s: float
    end_s: float
    model: Model

    @property
    def label(self) -> str:
        end = "the end" if math.isinf(self.end_s) else f"{self.end_s:g} s"
        return f"{self.start_s:g} s to {end}"


def _moments(model: Model) -> list[float]:
    """0 and every moment a timed effect starts or ends [s after the ride's first sample], in order."""
    return sorted({0.0, *(te.from_s for te in model.timed),
                   *(te.until_s for te in model.timed if math.isfinite(te.until_s))})


def regimes(model: Model) -> tuple[Regime, ...]:
    """The time-invariant models of a ride, in time order (one, the model itself, when nothing is timed)."""
    if not model.timed:
        return (Regime(0.0, math.inf, model),)
    check_timed(model, model.name)
    cuts = _moments(model)
    out: list[Regime] = []
    for start, end in zip(cuts, [*cuts[1:], math.inf], strict=True):
        active = tuple(te.effect for te in model.timed if te.from_s <= start and te.until_s >= end)
        effects = model.effects + active
        if out and out[-1].model.effects == effects:
            out[-1] = replace(out[-1], end_s=end)
            continue
        out.append(Regime(start, end, replace(model, effects=effects, timed=())))
    return tuple(out)


def check_timed(model: Model, source: str) -> None:
    """Every timed effect is one the realisations can switch mid-ride: of the body, keeping its nodes, at
    most once per regime where its kind allows one; raises :class:`RegimeError` naming the one at fault."""
    from moto_vib_ros.model.realisation import linear_part

    nodes = linear_part(replace(model, timed=())).node_names
    for i, te in enumerate(model.timed):
        where = f"{source}: timed effect {te.effect.label} (effects[{len(model.effects) + i}])"
        if not (math.isfinite(te.from_s) and te.from_s >= 0.0) or not te.until_s > te.from_s:
            raise RegimeError(f"{where}: from_s {te.from_s:g}, until_s {te.until_s:g}; expected 0 <= from_s < "
                              "until_s [s after the ride's first sample]")
        if te.effect.stage not in TIMED_STAGES:
            raise RegimeError(f"{where}: an effect of the sensors and inputs acts on a whole ride; expected from_s / "
                              "until_s only on effects of the body (its netlist, element laws, sources)")
        changed = linear_part(replace(model, effects=(*model.effects, te.effect), timed=())).node_names
        if changed != nodes:
            raise RegimeError(f"{where}: adds the node(s) {', '.join(n for n in changed if n not in nodes)}; expected "
                              "a timed effect that keeps the model's nodes (their state carries over the change)")
    for t in _moments(model):
        active = [te.effect for te in model.timed if te.from_s <= t < te.until_s]
        if (kind := repeated_once((*model.effects, *active))) is not None:  # two of a kind may follow each other
            raise RegimeError(f"{source}: more than one {kind} at {t:g} s after the ride's start; expected "
                              "at most one at a time")


def require_one_regime(model: Model, what: str) -> Model:
    """``model`` itself when nothing in it is timed; else a :class:`RegimeError` saying what ``what`` needs."""
    if model.timed:
        parts = ", ".join(f"{te.effect.label} from {te.from_s:g} s" for te in model.timed)
        raise RegimeError(f"model {model.name}: its effects change during the ride ({parts}); {what} needs one "
                          "regime: expected a model without from_s / until_s (simulate, validate, diagnose and "
                          "the node realise them)")
    return model


def regime_starts(t: np.ndarray, ride_start_s: float, parts: Sequence[Regime]) -> list[int]:
    """For each regime, the index of the first sample of ``t`` [s] in it (``ride_start_s`` is the ride's first
    sample's time); a regime that ends before ``t`` begins gets the index its successor gets."""
    return [int(np.searchsorted(t, ride_start_s + r.start_s, side="left")) if i else 0
            for i, r in enumerate(parts)]
