"""The lumped-parameter model as data: masses (nodes), spring-damper elements between them, inputs.

A model is a netlist: every element joins two nodes, or a node and a road input. Assembly
(:func:`assemble`) turns it into the matrices of the paper's eq. (1), ``M z'' + C z' + K z = F``, with
``F = Bk u + Bc u'`` for the road displacements ``u`` (eq. 2, 7).

Erratum (eq. 5 of the paper): the printed impedance matrix has diagonals ``m s^2 - c s - k`` and
couplings ``+(c s + k)``, and rows 8-9 put terms in the wrong columns. The physical matrix,
assembled here from the elements, is ``M s^2 + C s + K`` with diagonals ``m_i s^2 + (sum c) s +
(sum k)`` and couplings ``-(c s + k)``; node 8 couples to node 7 through element 8 and node 9 to
node 8 through element 9. See docs/paper_errata.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .effects import Effect, EffectConfigError, effects_from_list

STANDARD_GRAVITY = 9.80665  # m/s^2, ISO 80000-3


class ModelConfigError(ValueError):
    """A model description that cannot be used, with the file and field at fault."""


@dataclass(frozen=True)
class Node:
    """A lumped mass moving vertically. ``mass`` in kg."""

    name: str
    mass: float
    paper_index: int | None = None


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


@dataclass(frozen=True)
class Input:
    """A prescribed road displacement [m] acting through the elements attached to it."""

    name: str
    kind: str = "road_displacement"
    wheel: str | None = None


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
    extras: Mapping[str, Any] = field(default_factory=dict)
    effects: tuple[Effect, ...] = ()  # what the linear netlist lacks (moto_vib_ros.effects), in order added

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
            raise KeyError(f"unknown node {name!r}; nodes are {', '.join(self.node_names)}") from None

    def element(self, name: str) -> Element:
        for e in self.elements:
            if e.name == name:
                return e
        raise KeyError(f"unknown element {name!r}; elements are {', '.join(e.name for e in self.elements)}")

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

    def without_effects(self) -> Model:
        return replace(self, effects=())

    def with_mass(self, name: str, mass: float) -> Model:
        """A copy with one node's mass changed."""
        self.node_index(name)
        nodes = tuple(replace(n, mass=float(mass)) if n.name == name else n for n in self.nodes)
        return replace(self, nodes=nodes)


@dataclass(frozen=True)
class Matrices:
    """Assembled eq. (1): ``M z'' + C z' + K z = Bk u + Bc u'``.

    ``M, C, K`` are (n, n) in kg, N s/m, N/m; ``Bk`` (n, m) in N/m and ``Bc`` (n, m) in N s/m map the
    road displacements ``u`` (m) and velocities to forces.
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    Bk: np.ndarray
    Bc: np.ndarray
    node_names: tuple[str, ...]
    input_names: tuple[str, ...]


def assemble(model: Model) -> Matrices:
    """Build M, C, K, Bk, Bc from the element list (physically signed; corrects eq. 5's printed signs)."""
    n, m = len(model.nodes), len(model.inputs)
    node_idx = {name: i for i, name in enumerate(model.node_names)}
    input_idx = {name: j for j, name in enumerate(model.input_names)}
    M = np.diag(model.masses).astype(float)
    K = np.zeros((n, n))
    C = np.zeros((n, n))
    Bk = np.zeros((n, m))
    Bc = np.zeros((n, m))
    for e in model.elements:
        a = node_idx[e.a]
        if e.b in node_idx:
            b = node_idx[e.b]
            for mat, val in ((K, e.stiffness), (C, e.damping)):
                mat[a, a] += val
                mat[b, b] += val
                mat[a, b] -= val  # coupling -(c s + k): erratum 1, eq. (5) prints +(c s + k)
                mat[b, a] -= val
        else:
            j = input_idx[e.b]
            K[a, a] += e.stiffness
            C[a, a] += e.damping
            Bk[a, j] += e.stiffness
            Bc[a, j] += e.damping
    return Matrices(M, C, K, Bk, Bc, model.node_names, model.input_names)


# ---------------------------------------------------------------------------------------------------
# Loading and validation


def _fail(source: str, where: str, got: Any, expected: str) -> ModelConfigError:
    return ModelConfigError(f"{source}: field '{where}': got {got!r}, expected {expected}")


def _number(source: str, where: str, value: Any, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(source, where, value, "a number")
    x = float(value)
    if not math.isfinite(x):
        raise _fail(source, where, value, "a finite number")
    if positive and x <= 0:
        raise _fail(source, where, value, "a positive number")
    if nonneg and x < 0:
        raise _fail(source, where, value, "a number >= 0")
    return x


def _name(source: str, where: str, value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise _fail(source, where, value, "a non-empty name")
    return value


def _require(source: str, mapping: Mapping[str, Any], key: str, where: str) -> Any:
    if not isinstance(mapping, Mapping):
        raise _fail(source, where, mapping, "a mapping")
    if key not in mapping:
        full = f"{where}.{key}" if where else key
        raise ModelConfigError(f"{source}: field '{full}' is missing")
    return mapping[key]


def model_from_dict(data: Mapping[str, Any], source: str = "<model>") -> Model:
    """Build and validate a :class:`Model` from a parsed YAML mapping.

    Raises
    ------
    ModelConfigError
        Naming ``source``, the field, what was found and what was expected.
    """
    if not isinstance(data, Mapping):
        raise _fail(source, "<top level>", type(data).__name__, "a mapping with nodes, inputs, elements")
    raw_nodes = _require(source, data, "nodes", "")
    if not isinstance(raw_nodes, Sequence) or isinstance(raw_nodes, str) or not raw_nodes:
        raise _fail(source, "nodes", raw_nodes, "a non-empty list of {name, mass}")
    nodes: list[Node] = []
    for i, rn in enumerate(raw_nodes):
        w = f"nodes[{i}]"
        name = _name(source, f"{w}.name", _require(source, rn, "name", w))
        mass = _number(source, f"{w}.mass", _require(source, rn, "mass", w), positive=True)
        idx = rn.get("paper_index")
        nodes.append(Node(name, mass, int(idx) if isinstance(idx, int) else None))
    names = [n.name for n in nodes]
    dup = {x for x in names if names.count(x) > 1}
    if dup:
        raise _fail(source, "nodes", sorted(dup), "unique node names")

    raw_inputs = data.get("inputs", [])
    if not isinstance(raw_inputs, Sequence) or isinstance(raw_inputs, str):
        raise _fail(source, "inputs", raw_inputs, "a list of {name, kind}")
    inputs: list[Input] = []
    for i, ri in enumerate(raw_inputs):
        w = f"inputs[{i}]"
        name = _name(source, f"{w}.name", _require(source, ri, "name", w))
        kind = ri.get("kind", "road_displacement")
        if kind != "road_displacement":
            raise _fail(source, f"{w}.kind", kind, "'road_displacement'")
        if name in names:
            raise _fail(source, f"{w}.name", name, "a name not used by a node")
        wheel = ri.get("wheel")
        if wheel is not None and wheel not in names:
            raise _fail(source, f"{w}.wheel", wheel, f"one of the nodes ({', '.join(names)})")
        inputs.append(Input(name, kind, wheel))
    input_names = [x.name for x in inputs]

    raw_elements = _require(source, data, "elements", "")
    if not isinstance(raw_elements, Sequence) or isinstance(raw_elements, str) or not raw_elements:
        raise _fail(source, "elements", raw_elements, "a non-empty list of {name, between, stiffness, damping}")
    elements: list[Element] = []
    for i, re_ in enumerate(raw_elements):
        w = f"elements[{i}]"
        name = _name(source, f"{w}.name", _require(source, re_, "name", w))
        between = _require(source, re_, "between", w)
        if not isinstance(between, Sequence) or isinstance(between, str) or len(between) != 2:
            raise _fail(source, f"{w}.between", between, "a list of two names [node, node-or-input]")
        a, b = between
        if a in input_names and b in names:
            a, b = b, a  # keep the node first; the order of a two-terminal element carries no sign
        if a not in names:
            raise _fail(source, f"{w}.between[0]", a, f"one of the nodes ({', '.join(names)})")
        if b not in names and b not in input_names:
            raise _fail(source, f"{w}.between[1]", b, f"a node or input ({', '.join(names + input_names)})")
        if a == b:
            raise _fail(source, f"{w}.between", between, "two different ends")
        k = _number(source, f"{w}.stiffness", _require(source, re_, "stiffness", w), nonneg=True)
        c = _number(source, f"{w}.damping", _require(source, re_, "damping", w), nonneg=True)
        elements.append(Element(name, a, b, k, c))
    enames = [e.name for e in elements]
    dup = {x for x in enames if enames.count(x) > 1}
    if dup:
        raise _fail(source, "elements", sorted(dup), "unique element names")

    seat = _name(source, "seat", _require(source, data, "seat", ""))
    head = _name(source, "head", _require(source, data, "head", ""))
    for key, val in (("seat", seat), ("head", head)):
        if val not in names:
            raise _fail(source, key, val, f"one of the nodes ({', '.join(names)})")
    rider = _require(source, data, "rider", "")
    if not isinstance(rider, Sequence) or isinstance(rider, str) or not rider:
        raise _fail(source, "rider", rider, "a non-empty list of node names")
    for i, r in enumerate(rider):
        if r not in names:
            raise _fail(source, f"rider[{i}]", r, f"one of the nodes ({', '.join(names)})")
    gravity = _number(source, "gravity_m_s2", data.get("gravity_m_s2", STANDARD_GRAVITY), positive=True)

    model = Model(
        name=str(data.get("name", Path(source).stem)),
        nodes=tuple(nodes),
        elements=tuple(elements),
        inputs=tuple(inputs),
        seat=seat,
        head=head,
        rider=tuple(rider),
        gravity=gravity,
        source=str(data.get("source", "")),
        extras={k: v for k, v in data.items() if k not in _KNOWN_KEYS},
    )
    _check_connected(model, source)
    try:
        effects = effects_from_list(data.get("effects"), source, elements=enames, nodes=names)
    except EffectConfigError as exc:
        raise ModelConfigError(str(exc)) from None
    return replace(model, effects=effects)


_KNOWN_KEYS = {"name", "source", "gravity_m_s2", "nodes", "inputs", "elements", "seat", "head", "rider",
               "effects"}


def _check_connected(model: Model, source: str) -> None:
    """Every node must reach a road input through elements with stiffness (else K is singular)."""
    grounded = {e.a for e in model.elements if e.b in model.input_names and e.stiffness > 0}
    adjacency: dict[str, set[str]] = {n: set() for n in model.node_names}
    for e in model.elements:
        if e.b in adjacency and e.stiffness > 0:
            adjacency[e.a].add(e.b)
            adjacency[e.b].add(e.a)
    reached = set(grounded)
    frontier = list(grounded)
    while frontier:
        for nb in adjacency[frontier.pop()]:
            if nb not in reached:
                reached.add(nb)
                frontier.append(nb)
    lost = [n for n in model.node_names if n not in reached]
    if lost:
        raise ModelConfigError(
            f"{source}: field 'elements': node(s) {', '.join(lost)} are not connected to any road input "
            "through elements with stiffness > 0; expected every node to be supported (a free-floating "
            "mass has no static equilibrium)"
        )


def load_model(path: str | Path | None = None) -> Model:
    """Load and validate a model YAML file (default: the paper's model, ``config/paper_model.yaml``)."""
    p = Path(path) if path is not None else default_model_path()
    source = str(p)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ModelConfigError(f"{source}: cannot read model file ({exc.strerror})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ModelConfigError(f"{source}: not valid YAML ({exc})") from None
    return model_from_dict(data, source)


def package_share() -> Path:
    """The folder holding ``config/`` and ``bags/``: the ament share dir, or the source tree."""
    here = Path(__file__).resolve().parent.parent
    if (here / "config" / "paper_model.yaml").exists():
        return here
    try:  # installed by colcon on a real ROS 2 install
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("moto_vib_ros"))
    except Exception:  # noqa: BLE001 - any failure means "not installed with ament"
        import sys

        return Path(sys.prefix) / "share" / "moto_vib_ros"


def default_model_path() -> Path:
    return package_share() / "config" / "paper_model.yaml"


def model_to_dict(model: Model) -> dict[str, Any]:
    """The YAML-ready mapping of a model (inverse of :func:`model_from_dict`)."""
    data: dict[str, Any] = {
        "name": model.name,
        "source": model.source,
        "gravity_m_s2": model.gravity,
        "nodes": [
            {"name": n.name, "mass": n.mass, **({"paper_index": n.paper_index} if n.paper_index else {})}
            for n in model.nodes
        ],
        "inputs": [
            {"name": i.name, "kind": i.kind, **({"wheel": i.wheel} if i.wheel else {})} for i in model.inputs
        ],
        "elements": [
            {"name": e.name, "between": [e.a, e.b], "stiffness": e.stiffness, "damping": e.damping}
            for e in model.elements
        ],
        "seat": model.seat,
        "head": model.head,
        "rider": list(model.rider),
    }
    if model.effects:
        data["effects"] = [e.to_dict() for e in model.effects]
    data.update(dict(model.extras))
    return data


def save_model(model: Model, path: str | Path) -> Path:
    p = Path(path)
    p.write_text(yaml.safe_dump(model_to_dict(model), sort_keys=False))
    return p
