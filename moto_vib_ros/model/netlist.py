"""The lumped-parameter model as data: masses (nodes), spring-damper elements between them, inputs,
and the effects the linear netlist lacks (:mod:`moto_vib_ros.model.effects`).

A model is a netlist: every element joins two nodes, or a node and a road input.
:func:`~moto_vib_ros.model.assembly.assemble` turns it into the matrices of the paper's eq. (1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from moto_vib_ros.errors import UnknownNameError
from moto_vib_ros.model.effects import Effect
from moto_vib_ros.topics import STANDARD_GRAVITY  # m/s^2, ISO 80000-3 (the contract's)


@dataclass(frozen=True)
class Node:
    """A lumped mass moving vertically. ``mass`` in kg."""

    name: str
    mass: float
    paper_index: int | None = None
    paper: str | None = None  # the paper's symbol, kept as a label


@dataclass(frozen=True)
class Element:
    """A linear spring (``stiffness`` N/m) in parallel with a viscous damper (``damping`` N s/m).

    ``a`` and ``b`` are node names, or ``b`` an input name (road displacement).
    """

    name: str
    a: str
    b: str
    stiffness: float
    damping: float
    paper: str | None = None  # the paper's symbols, e.g. "k1, c1", kept as a label


@dataclass(frozen=True)
class Input:
    """A prescribed road displacement [m] acting through the elements attached to it."""

    name: str
    kind: str = "road_displacement"
    wheel: str | None = None


@dataclass(frozen=True)
class TimedEffect:
    """An effect that acts from ``from_s`` until ``until_s`` [s after the ride's first sample] only: a rider
    who changes posture, a passenger who gets off, a tyre changed at a stop
    (:func:`~moto_vib_ros.model.regimes.regimes` cuts the ride into the time-invariant models between)."""

    effect: Effect
    from_s: float = 0.0
    until_s: float = math.inf

    def to_dict(self) -> dict:
        out = self.effect.to_dict()
        if self.from_s > 0.0:
            out["from_s"] = self.from_s
        if math.isfinite(self.until_s):
            out["until_s"] = self.until_s
        return out


@dataclass(frozen=True)
class Model:
    """A motorcycle-rider model: nodes, elements, inputs, and which nodes are seat, head, rider."""

    name: str
    nodes: tuple[Node, ...]
    elements: tuple[Element, ...]
    inputs: tuple[Input, ...]
    seat: str
    head: str
    rider: tuple[str, ...]
    gravity: float = STANDARD_GRAVITY
    source: str = ""
    effects: tuple[Effect, ...] = ()  # what the linear netlist lacks (moto_vib_ros.model.effects), in order added
    timed: tuple[TimedEffect, ...] = ()  # effects of a part of the ride only (moto_vib_ros.model.regimes)
    comment: str = ""  # the model file's leading comment block, written back on save

    @property
    def node_names(self) -> tuple[str, ...]:
        return tuple(n.name for n in self.nodes)

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(i.name for i in self.inputs)

    def node_index(self, name: str) -> int:
        try:
            return self.node_names.index(name)
        except ValueError:
            raise UnknownNameError(f"unknown node {name!r}; nodes are {', '.join(self.node_names)}") from None

    def element(self, name: str) -> Element:
        for e in self.elements:
            if e.name == name:
                return e
        raise UnknownNameError(f"unknown element {name!r}; elements are {', '.join(e.name for e in self.elements)}")

    @property
    def masses(self) -> np.ndarray:
        return np.array([n.mass for n in self.nodes])

    def with_element(self, name: str, *, stiffness: float | None = None, damping: float | None = None) -> Model:
        """A copy with one element's stiffness and/or damping changed."""
        self.element(name)
        elements = tuple(
            replace(
                e,
                stiffness=e.stiffness if stiffness is None else float(stiffness),
                damping=e.damping if damping is None else float(damping),
            )
            if e.name == name
            else e
            for e in self.elements
        )
        return replace(self, elements=elements)

    def with_effects(self, *effects: Effect) -> Model:
        """A copy with ``effects`` appended (after the model's own)."""
        return replace(self, effects=self.effects + tuple(effects))

    def with_mass(self, name: str, mass: float) -> Model:
        """A copy with one node's mass changed."""
        self.node_index(name)
        nodes = tuple(replace(n, mass=float(mass)) if n.name == name else n for n in self.nodes)
        return replace(self, nodes=nodes)


