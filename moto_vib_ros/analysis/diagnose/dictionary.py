"""The element dictionary: first-order (Born) responses of a path's compared outputs to functions of one
element's predicted motion (``e``, ``v``, ``e^3``, ``|v| v``, ``v [v > 0]``, ``sign v``), fed through the
linear model as that element's tension. It screens element effects and measures a residual's nonlinear
share."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose.comparisons import Comparison
from moto_vib_ros.analysis.diagnose.residuals import (
    RideData,
    across_seat_drive,
    bandpass,
    output_names,
    road_inputs,
)
from moto_vib_ros.dynamics.nonlinear import element_tension_input
from moto_vib_ros.dynamics.simulate import simulate
from moto_vib_ros.dynamics.statespace import across_seat_elements, mode_state_space, rider_chain
from moto_vib_ros.model import Model
from moto_vib_ros.model.realisation import InputTransform, element_ends, linear_part


@dataclass
class ElementResponses:
    """Band-passed responses of a path's compared outputs to functions of one element's motion."""

    kind: ClassVar[str] = "element"  # what a kind screening it names (:attr:`~.kinds.base.Kind.screens`)
    element: str
    path: str
    basis: dict[str, dict[Comparison, np.ndarray]]  # basis name -> comparison -> (N,) response
    v_scale: float


def _element_kinematics(model: Model, data: RideData, stop: int, realisation: str, elements: list[str]
                        ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Predicted (elongation, rate) of each element along the path (linear part of the model)."""
    lin = linear_part(model)
    res, u = _path_motion(model, data, stop, realisation)
    return _pair_kinematics(lin, res, u, data.t[:stop], realisation,
                            {name: element_ends(lin, name) for name in elements})


def _path_motion(model: Model, data: RideData, stop: int, realisation: str) -> tuple[Any, np.ndarray]:
    """The linear part's response on the path (every output) and its driving inputs."""
    lin = linear_part(model)
    ss = mode_state_space(lin, realisation)
    if realisation == "road":
        u = road_inputs(model, data, stop)
    else:
        u = data.true(T.IMU_SEAT, InputTransform(model), slice(0, stop))[:, None]
        ends = across_seat_drive(model, data, stop)
        if ends is not None:
            u = np.hstack([u, ends])
    return simulate(ss, data.t[:stop], u), u


def _pair_kinematics(lin: Model, res: Any, u: np.ndarray, t: np.ndarray, realisation: str,
                     pairs: dict[str, tuple[str, str]]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(elongation, rate) of ``upper - lower`` for each named pair of ends (nodes or road inputs)."""
    pre, q = ("disp", "vel") if realisation == "road" else ("rel_disp", "rel_vel")
    stop = t.size
    out = {}
    for name, (lower, upper) in pairs.items():
        e = np.zeros(stop)
        v = np.zeros(stop)
        for node, sign in ((upper, 1.0), (lower, -1.0)):
            if f"{pre}.{node}" in res.output_names:
                e += sign * res[f"{pre}.{node}"]
                v += sign * res[f"{q}.{node}"]
            elif node in lin.input_names:
                j = lin.input_names.index(node)
                e -= sign * u[:, j]
                v -= sign * np.gradient(u[:, j], t)
        out[name] = (e, v)
    return out


def _with_pad_share(y: np.ndarray, keys: list[Comparison], tension: np.ndarray, across: bool) -> np.ndarray:
    """Born responses ``y`` (N, keys) with an element across the seat's own tension added to the ``force``
    comparisons: the seat pad carries the rider's inertia less that element's force (statespace)."""
    if not across:
        return y
    return y + np.array([k.output == "force" for k in keys], float) * tension[:, None]


def path_elements(model: Model, realisation: str) -> list[str]:
    """Elements whose force reaches the path's compared outputs."""
    lin = linear_part(model)
    rider = set(rider_chain(lin))
    names = []
    for el in lin.elements:
        lower, upper = element_ends(lin, el.name)
        if realisation == "imu_seat" and upper not in rider and lower not in rider:
            continue
        if realisation == "road" and (upper in rider and (lower in rider)):
            continue  # inside the rider: screened on the rider path
        names.append(el.name)
    return names


BASES = {
    "e": lambda e, v, vs: e,
    "v": lambda e, v, vs: v,
    "e3": lambda e, v, vs: e**3,
    "vabsv": lambda e, v, vs: np.abs(v) * v,
    "vpos": lambda e, v, vs: v * (v > 0),
    "sign": lambda e, v, vs: np.tanh(v / vs),
}
LINEAR_BASES = ("e", "v")


def element_dictionary(model: Model, data: RideData, stop: int, realisation: str, keys: list[Comparison],
                       elements: list[str] | None = None) -> list[ElementResponses]:
    """First-order (Born) responses: the linear model driven by ``-phi(e, v)`` on each element."""
    lin = linear_part(model)
    elements = path_elements(model, realisation) if elements is None else elements
    kin = _element_kinematics(model, data, stop, realisation, elements)
    t = data.t[:stop]
    names = output_names(lin)
    crossing = {el.name for el, _, _ in across_seat_elements(lin)}
    out = []
    for name in elements:
        e, v = kin[name]
        ss = mode_state_space(lin, realisation, [element_tension_input(lin, name)]).select_outputs(
            [names[k.output] for k in keys])
        vs = max(1e-3, 0.02 * float(np.std(v)))
        across = name in crossing  # its tension is off the seat pad's force too
        basis: dict[str, dict[Comparison, np.ndarray]] = {}
        for bname, fn in BASES.items():
            phi = fn(e, v, vs)
            U = np.zeros((stop, ss.n_inputs))
            U[:, -1] = phi  # the element tension input; its pair of forces is in the realisation
            y = _with_pad_share(simulate(ss, t, U, x0="zero").y, keys, phi, across)
            basis[bname] = {k: bandpass(y[:, i], data.fs) for i, k in enumerate(keys)}
        if max(float(np.std(basis["v"][k])) for k in keys) < 1e-12:
            continue  # no path from this element to what is measured
        out.append(ElementResponses(name, realisation, basis, vs))
    return out




@dataclass
class StructuralResponses:
    """First-order responses of a path's compared outputs to a change of the linear netlist.

    ``kind`` ``pair`` (a new element between two unjoined ends: bases ``e``, ``v``) or ``mass`` (a node's
    mass: basis ``a``, the node's absolute acceleration, entering as the inertia force ``-dm a``). A response
    is per unit coefficient. (An existing element's k and c use :class:`ElementResponses`' ``e``, ``v``.)
    """

    kind: str
    target: str | tuple[str, str]
    path: str
    basis: dict[str, dict[Comparison, np.ndarray]]


def unjoined_pairs(model: Model, realisation: str) -> list[tuple[str, str]]:
    """``(lower, upper)`` ends no element joins: on the road path motorcycle nodes and road inputs, and a
    sprung motorcycle node other than the seat with a rider segment (across the seat: the rider's arms on the
    handlebar, a backrest; the full model holds both ends); on the rider path the seat and rider segments."""
    lin = linear_part(model)
    rider = set(rider_chain(lin))
    motorcycle = [n for n in lin.node_names if n not in rider]
    side = (motorcycle + list(lin.input_names) if realisation == "road"
            else [lin.seat] + [n for n in lin.node_names if n in rider])
    joined = {frozenset((e.a, e.b)) for e in lin.elements}
    pairs = []
    for i, a in enumerate(side):
        for b in side[i + 1:]:
            if frozenset((a, b)) in joined or (a in lin.input_names and b in lin.input_names):
                continue
            road = next((x for x in (a, b) if x in lin.input_names), None)
            if road is not None and any(i.wheel in (a, b) for i in lin.inputs if i.name != road):
                continue  # one axle's road cannot touch the other wheel
            pairs.append((b, a) if b in lin.input_names else (a, b))  # (lower, upper): a road input is lower
    if realisation == "road":  # the rider touches the sprung motorcycle only (no wheel, no tyre's node)
        unsprung = {x for e in lin.elements for x in (e.a, e.b) if {e.a, e.b} & set(lin.input_names)}
        pairs += [(m, r) for m in motorcycle if m != lin.seat and m not in unsprung for r in lin.node_names
                  if r in rider and frozenset((m, r)) not in joined]
    return pairs


def path_masses(model: Model, realisation: str) -> list[str]:
    """Nodes whose mass change is screened on the path (the rider's on the rider path)."""
    lin = linear_part(model)
    rider = set(rider_chain(lin))
    return [n for n in lin.node_names if (n in rider) == (realisation == "imu_seat")]


def structural_dictionary(model: Model, data: RideData, stop: int, realisation: str, keys: list[Comparison]
                          ) -> list[StructuralResponses]:
    """Born responses of ``keys`` to a new element between each unjoined pair and to each path node's mass
    (on the linear part of ``model``)."""
    lin = linear_part(model)
    t = data.t[:stop]
    names = output_names(lin)
    rider = set(lin.rider)
    res, u = _path_motion(model, data, stop, realisation)
    targets: list[tuple[str, str | tuple[str, str], tuple[str, str] | None]] = (
        [("pair", p, p) for p in unjoined_pairs(model, realisation)]
        + [("mass", n, None) for n in path_masses(model, realisation)])
    kin = _pair_kinematics(lin, res, u, t, realisation,
                           {str(i): ends for i, (_, _, ends) in enumerate(targets) if ends is not None})
    out = []
    for i, (kind, target, ends) in enumerate(targets):
        vec = np.zeros(len(lin.nodes))
        if ends is not None:
            lower, upper = ends
            vec[lin.node_index(upper)] -= 1.0  # a tension pulls the upper end down, the lower end up
            if lower in lin.node_names:
                vec[lin.node_index(lower)] += 1.0
            e, v = kin[str(i)]
            phis = {"e": e, "v": v}
        else:
            vec[lin.node_index(str(target))] = 1.0
            phis = {"a": res[f"acc.{target}"]}
        ss = mode_state_space(lin, realisation, [("change", vec)]).select_outputs(
            [names[k.output] for k in keys])
        # an element from the rider to the motorcycle off the seat takes its own force off the seat pad
        across = ends is not None and (ends[0] in rider) != (ends[1] in rider) and lin.seat not in ends
        basis = {}
        for bname, phi in phis.items():
            U = np.zeros((stop, ss.n_inputs))
            U[:, -1] = phi
            y = _with_pad_share(simulate(ss, t, U, x0="zero").y, keys, phi, across)
            basis[bname] = {k: bandpass(y[:, j], data.fs) for j, k in enumerate(keys)}
        if max(float(np.std(b[k])) for b in basis.values() for k in keys) < 1e-12:
            continue  # no path from this change to what is measured
        out.append(StructuralResponses(kind, target, realisation, basis))
    return out
