"""The element dictionary: first-order (Born) responses of a path's compared outputs to functions of one
element's predicted motion (``e``, ``v``, ``e^3``, ``|v| v``, ``v [v > 0]``, ``sign v``), fed through the
linear model as that element's tension. It screens element effects and measures a residual's nonlinear
share."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose.residuals import RideData, bandpass, output_names, road_inputs
from moto_vib_ros.dynamics.nonlinear import element_tension_input
from moto_vib_ros.dynamics.simulate import simulate
from moto_vib_ros.dynamics.statespace import free_nodes_for, mode_state_space
from moto_vib_ros.model import Model
from moto_vib_ros.model.realisation import InputTransform, element_ends, linear_part


@dataclass
class ElementResponses:
    """Band-passed responses of a path's compared outputs to functions of one element's motion."""

    element: str
    path: str
    basis: dict[str, dict[str, np.ndarray]]  # basis name -> comparison key -> (N,) response
    v_scale: float


def _element_kinematics(model: Model, data: RideData, stop: int, realisation: str, elements: list[str]
                        ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Predicted (elongation, rate) of each element along the path (linear part of the model)."""
    lin = linear_part(model)
    t = data.t[:stop]
    ss = mode_state_space(lin, realisation)
    if realisation == "road":
        u = road_inputs(model, data, stop)
        pre, q = "disp", "vel"
    else:
        u = data.true(T.IMU_SEAT, InputTransform(model), slice(0, stop))[:, None]
        pre, q = "rel_disp", "rel_vel"
    res = simulate(ss, t, u)
    out = {}
    for name in elements:
        lower, upper = element_ends(lin, name)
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


def path_elements(model: Model, realisation: str) -> list[str]:
    """Elements whose force reaches the path's compared outputs."""
    lin = linear_part(model)
    rider = set(free_nodes_for(lin, [lin.seat]))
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


def element_dictionary(model: Model, data: RideData, stop: int, realisation: str, keys: list[str],
                       elements: list[str] | None = None) -> list[ElementResponses]:
    """First-order (Born) responses: the linear model driven by ``-phi(e, v)`` on each element."""
    lin = linear_part(model)
    elements = path_elements(model, realisation) if elements is None else elements
    kin = _element_kinematics(model, data, stop, realisation, elements)
    t = data.t[:stop]
    names = output_names(lin)
    out = []
    for name in elements:
        e, v = kin[name]
        ss = mode_state_space(lin, realisation, [element_tension_input(lin, name)]).select_outputs(
            [names[k.split(".")[1]] for k in keys])
        vs = max(1e-3, 0.02 * float(np.std(v)))
        basis: dict[str, dict[str, np.ndarray]] = {}
        for bname, fn in BASES.items():
            phi = fn(e, v, vs)
            U = np.zeros((stop, ss.n_inputs))
            U[:, -1] = phi  # the element tension input; its pair of forces is in the realisation
            res = simulate(ss, t, U, x0="zero")
            basis[bname] = {k: bandpass(res.y[:, i], data.fs) for i, k in enumerate(keys)}
        if max(float(np.std(basis["v"][k])) for k in keys) < 1e-12:
            continue  # no path from this element to what is measured
        out.append(ElementResponses(name, realisation, basis, vs))
    return out


