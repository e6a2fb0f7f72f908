"""Model files: YAML in, validated :class:`~moto_vib_ros.model.netlist.Model` out, and back.

Loading is strict: every field is checked (type, finite, physical bounds that keep the assembled
matrices well-conditioned), names must resolve, every node must be supported, and an unknown key is
refused naming it with the nearest known key. ``load -> save -> load`` is the identity, including the
file's leading comment block and the ``paper:`` labels of nodes and elements.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.model.effects import Effect, EffectConfigError, ModelNames, check_once, effect_from_dict
from moto_vib_ros.model.keys import YamlLimitError, did_you_mean, load_yaml_limited, short, unknown_key
from moto_vib_ros.model.netlist import STANDARD_GRAVITY, Element, Input, Model, Node, TimedEffect
from moto_vib_ros.model.regimes import RegimeError, check_timed

# Physical bounds (SI): far beyond any vehicle or body, and inside what the solvers condition well.
MASS_RANGE_KG = (1e-3, 1e5)
STIFFNESS_MAX_N_M = 1e9
DAMPING_MAX_N_S_M = 1e7
MAX_NODES = 100  # lumped vehicle-rider models of the literature have 4 to 30 DOF
MAX_ELEMENTS = 1000
GRAVITY_RANGE_M_S2 = (0.1, 100.0)

TOP_KEYS = ("name", "source", "gravity_m_s2", "nodes", "inputs", "elements", "seat", "head", "rider", "effects")
NODE_KEYS = ("name", "mass", "paper_index", "paper")
INPUT_KEYS = ("name", "kind", "wheel")
ELEMENT_KEYS = ("name", "between", "stiffness", "damping", "paper")
TIMING_KEYS = ("from_s", "until_s")  # an effect of a part of the ride (moto_vib_ros.model.regimes)
MAX_RIDE_S = 1e6  # about 11 days: far beyond a ride


class ModelConfigError(MotoVibError):
    """A model description that cannot be used, with the file and field at fault."""


def _fail(source: str, where: str, got: Any, expected: str) -> ModelConfigError:
    return ModelConfigError(f"{source}: field '{where}': got {short(got)}, expected {expected}")


def _number(source: str, where: str, value: Any, low: float, high: float, what: str) -> float:
    """A finite number in [low, high]; ``what`` names the quantity and unit, e.g. 'mass [kg]'."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(source, where, value, f"a number ({what})")
    x = float(value)
    if not math.isfinite(x):
        raise _fail(source, where, value, f"a finite number ({what})")
    if x < low:
        sign = "a number >= 0" if low == 0 else "a positive number"
        raise _fail(source, where, value, f"{sign} ({what}, from {low:g} to {high:g})")
    if x > high:
        raise _fail(source, where, value, f"a number <= {high:g} ({what}; beyond it the model is ill-conditioned)")
    return x


def _name(source: str, where: str, value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise _fail(source, where, value, "a non-empty name")
    return value


def _label(source: str, where: str, value: Any) -> str | None:
    if value is None:
        return None
    if not isinstance(value, str):
        raise _fail(source, where, value, "a text label")
    return value


def _mapping(source: str, where: str, value: Any, known: Sequence[str], what: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise _fail(source, where or "<top level>", type(value).__name__ if where == "" else value, what)
    key = unknown_key(value, known)
    if key is not None:
        full = f"{where}.{key}" if where else str(key)
        raise ModelConfigError(f"{source}: field '{full}': unknown key{did_you_mean(key, known)}; expected only "
                               f"{', '.join(known)}")
    return value


def _require(source: str, mapping: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in mapping:
        full = f"{where}.{key}" if where else key
        raise ModelConfigError(f"{source}: field '{full}' is missing")
    return mapping[key]


def _list(source: str, where: str, value: Any, what: str, *, non_empty: bool = True) -> Sequence[Any]:
    if not isinstance(value, Sequence) or isinstance(value, str) or (non_empty and not value):
        raise _fail(source, where, value, what)
    return value


def _unique(source: str, where: str, names: Sequence[str], what: str) -> None:
    dup = sorted({x for x in names if names.count(x) > 1})
    if dup:
        raise _fail(source, where, dup, what)


# the model file's schema checked key by key in the file's order: long, each check one line
def model_from_dict(data: Any, source: str = "<model>", comment: str = "") -> Model:
    """Build and validate a :class:`Model` from a parsed YAML mapping.

    Raises
    ------
    ModelConfigError
        Naming ``source``, the field, what was found and what was expected.
    """
    data = _mapping(source, "", data, TOP_KEYS, "a mapping with nodes, inputs, elements")
    nodes: list[Node] = []
    node_list = _list(source, "nodes", _require(source, data, "nodes", ""), "a non-empty list of {name, mass}")
    if len(node_list) > MAX_NODES:
        raise _fail(source, "nodes", f"{len(node_list)} nodes", f"at most {MAX_NODES} (a lumped vehicle-rider "
                    "model; its frequency responses grow with the square of the nodes)")
    for i, rn in enumerate(node_list):
        w = f"nodes[{i}]"
        _mapping(source, w, rn, NODE_KEYS, "a mapping {name, mass}")
        idx = rn.get("paper_index")
        if idx is not None and (isinstance(idx, bool) or not isinstance(idx, int)):
            raise _fail(source, f"{w}.paper_index", idx, "an integer")
        nodes.append(Node(_name(source, f"{w}.name", _require(source, rn, "name", w)),
                          _number(source, f"{w}.mass", _require(source, rn, "mass", w), *MASS_RANGE_KG,
                                  "mass [kg]"),
                          idx, _label(source, f"{w}.paper", rn.get("paper"))))
    names = [n.name for n in nodes]
    _unique(source, "nodes", names, "unique node names")

    inputs: list[Input] = []
    for i, ri in enumerate(_list(source, "inputs", data.get("inputs", []), "a list of {name, kind}", non_empty=False)):
        w = f"inputs[{i}]"
        _mapping(source, w, ri, INPUT_KEYS, "a mapping {name, kind}")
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
    _unique(source, "inputs", input_names, "unique input names")

    elements: list[Element] = []
    raw_elements = _list(source, "elements", _require(source, data, "elements", ""),
                         "a non-empty list of {name, between, stiffness, damping}")
    if len(raw_elements) > MAX_ELEMENTS:
        raise _fail(source, "elements", f"{len(raw_elements)} elements", f"at most {MAX_ELEMENTS}")
    for i, re_ in enumerate(raw_elements):
        w = f"elements[{i}]"
        _mapping(source, w, re_, ELEMENT_KEYS, "a mapping {name, between, stiffness, damping}")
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
        k = _number(source, f"{w}.stiffness", _require(source, re_, "stiffness", w), 0.0, STIFFNESS_MAX_N_M,
                    "stiffness [N/m]")
        c = _number(source, f"{w}.damping", _require(source, re_, "damping", w), 0.0, DAMPING_MAX_N_S_M,
                    "damping [N s/m]")
        elements.append(Element(name, a, b, k, c, _label(source, f"{w}.paper", re_.get("paper"))))
    _unique(source, "elements", [e.name for e in elements], "unique element names")

    seat = _name(source, "seat", _require(source, data, "seat", ""))
    head = _name(source, "head", _require(source, data, "head", ""))
    for key, val in (("seat", seat), ("head", head)):
        if val not in names:
            raise _fail(source, key, val, f"one of the nodes ({', '.join(names)})")
    rider = _list(source, "rider", _require(source, data, "rider", ""), "a non-empty list of node names")
    for i, r in enumerate(rider):
        if r not in names:
            raise _fail(source, f"rider[{i}]", r, f"one of the nodes ({', '.join(names)})")
    if head == seat:
        raise _fail(source, "head", head, "a node other than the seat (STH is the head's motion over the seat's)")
    if head not in rider:
        raise _fail(source, "head", head, f"one of the rider's segments ({', '.join(rider)})")
    if seat in rider:
        raise _fail(source, "seat", seat, "the seat pan, not one of the rider's segments (the seat force is theirs)")
    gravity = _number(source, "gravity_m_s2", data.get("gravity_m_s2", STANDARD_GRAVITY), *GRAVITY_RANGE_M_S2,
                      "gravity [m/s^2]")
    try:
        effects, timed = _effects(data.get("effects"), source, ModelNames(
            names, [e.name for e in elements], input_names, [(e.a, e.b) for e in elements]))
    except EffectConfigError as exc:
        raise ModelConfigError(str(exc)) from None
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
        effects=effects,
        timed=timed,
        comment=comment,
    )
    _check_connected(model, source)
    try:
        check_timed(model, source)
    except RegimeError as exc:
        raise ModelConfigError(str(exc)) from None
    return model


def _effects(raw: Any, source: str, names: ModelNames) -> tuple[tuple[Effect, ...], tuple[TimedEffect, ...]]:
    """The ``effects:`` list: those of the whole ride, and those with ``from_s`` / ``until_s`` [s after the
    ride's first sample]."""
    if raw is None:
        return (), ()
    if not isinstance(raw, Sequence) or isinstance(raw, str):
        raise ModelConfigError(f"{source}: field 'effects': got {short(raw)}, expected a list of {{effect: ...}}")
    whole: list[Effect] = []
    timed: list[TimedEffect] = []
    for i, entry in enumerate(raw):
        where = f"effects[{i}]"
        timing = {k: entry[k] for k in TIMING_KEYS if k in entry} if isinstance(entry, Mapping) else {}
        if not timing:
            whole.append(effect_from_dict(entry, where, source, names))
            continue
        effect = effect_from_dict({k: v for k, v in entry.items() if k not in TIMING_KEYS}, where, source, names)
        span = [_number(source, f"{where}.{k}", timing[k], 0.0, MAX_RIDE_S, f"{k} [s after the ride's first sample]")
                if k in timing else default for k, default in zip(TIMING_KEYS, (0.0, math.inf), strict=True)]
        if span[1] <= span[0]:
            raise _fail(source, f"{where}.until_s", span[1], f"a time after from_s ({span[0]:g} s)")
        timed.append(TimedEffect(effect, *span))
    check_once(whole, source)
    return tuple(whole), tuple(timed)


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


def _leading_comment(text: str) -> str:
    lines = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lines.append(line)
    return "\n".join(lines)


def load_model(path: str | Path | None = None) -> Model:
    """Load and validate a model YAML file (default: the paper's model, ``config/paper_model.yaml``)."""
    p = Path(path) if path is not None else default_model_path()
    source = str(p)
    if p.exists() and not p.is_file():  # a FIFO blocks the read, /dev/zero never ends
        raise ModelConfigError(f"{source}: not a regular file (a folder, pipe or device?); expected a model YAML")
    try:
        text = p.read_text()
    except OSError as exc:
        raise ModelConfigError(f"{source}: cannot read model file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ModelConfigError(f"{source}: not a UTF-8 text file; expected a model YAML") from None
    try:
        data = load_yaml_limited(text, source)
    except YamlLimitError as exc:
        raise ModelConfigError(str(exc)) from None
    return model_from_dict(data, source, _leading_comment(text))


def package_share() -> Path:
    """The folder holding ``config/`` and ``bags/``: the ament share dir, or the source tree."""
    here = Path(__file__).resolve().parents[2]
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


def _without_none(d: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in d.items() if v is not None}


def model_to_dict(model: Model) -> dict[str, Any]:
    """The YAML-ready mapping of a model (inverse of :func:`model_from_dict`)."""
    data: dict[str, Any] = {
        "name": model.name,
        "source": model.source,
        "gravity_m_s2": model.gravity,
        "nodes": [_without_none({"name": n.name, "mass": n.mass, "paper_index": n.paper_index, "paper": n.paper})
                  for n in model.nodes],
        "inputs": [_without_none({"name": i.name, "kind": i.kind, "wheel": i.wheel}) for i in model.inputs],
        "elements": [_without_none({"name": e.name, "between": [e.a, e.b], "stiffness": e.stiffness,
                                    "damping": e.damping, "paper": e.paper}) for e in model.elements],
        "seat": model.seat,
        "head": model.head,
        "rider": list(model.rider),
    }
    if model.effects or model.timed:
        data["effects"] = [e.to_dict() for e in model.effects] + [te.to_dict() for te in model.timed]
    return data


def model_to_yaml(model: Model) -> str:
    """The model file's text: its leading comment block, then the mapping."""
    head = model.comment + "\n" if model.comment else ""
    return head + yaml.safe_dump(model_to_dict(model), sort_keys=False)


def save_model(model: Model, path: str | Path) -> Path:
    p = Path(path)
    p.write_text(model_to_yaml(model))
    return p
