"""Which parameter to change: elasticities of comfort metrics, and a bounded optimisation.

Parameters are named ``k:<element>``, ``c:<element>`` (stiffness, damping) and ``m:<node>`` (mass) of
the model file's netlist, and ``<effect>[:<target>].<parameter>`` of its linear and element effects
(e.g. ``rider_mass_scale.scale``, ``asymmetric_damping:rear_suspension.c_rebound``).
Derivatives are analytic with respect to the realised (equivalent linear) netlist, by direct
differentiation of the impedance solve (eq. 9): ``Imp Z = F``  =>  ``dZ/dp = Imp^-1 (dF/dp - dImp/dp Z)``;
a parameter reaches the realised netlist through the model's effects (``rider_mass_scale`` scales the
rider masses, an element effect's linearisation sets its element's ``k`` or ``c``), and that map is
differentiated by central differences (it is linear or polynomial in the parameter, so they are exact
to round-off). The elasticity is ``(dM/dp) p / M``.

Metrics (the paper's section 5.4 in numbers):

* ``sth_peak`` / ``am_peak`` - the peak magnitude (envelope theorem: the derivative at the fixed
  peak frequency);
* ``sth_peak_hz`` - the STH resonance frequency (implicit differentiation of ``d|STH|/df = 0``);
* ``seat_aw`` / ``head_aw`` - ISO 2631-1 Wk-weighted r.m.s. vertical acceleration on an ISO 8608
  road of a class at a speed, from the spectra: ``a_w^2 = int |Wk|^2 |w^2 H|^2 G_t df`` (0.5-80 Hz),
  ``G_t(f) = Gd(n0) n0^2 v / f^2`` (ISO 8608, waviness 2), rear input delayed by ``wheelbase / v`` (the
  model's own ``wheelbase_delay`` unless the road excitation names a wheelbase).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from moto_vib_ros.dynamics.frequency import impedance_solve
from moto_vib_ros.errors import MotoVibError, UnknownNameError
from moto_vib_ros.model import Model, assemble
from moto_vib_ros.model.effects import Stage
from moto_vib_ros.model.realisation import InputTransform, equivalent_linear

ISO8608_GD0 = {"A": 16e-6, "B": 64e-6, "C": 256e-6, "D": 1024e-6, "E": 4096e-6}  # m^3 at n0 = 0.1 /m
METRICS = ("sth_peak", "am_peak", "sth_peak_hz", "seat_aw", "head_aw")


@dataclass(frozen=True)
class RoadExcitation:
    """An ISO 8608 road class ridden at a speed (for the ``*_aw`` metrics).

    ``wheelbase_m``: the rear wheel meets the profile ``wheelbase_m / speed`` later; None takes the
    model's own ``wheelbase_delay`` effect (or, without one, both wheels at the same instant, as the
    paper, eq. 2); 0 forces the paper's same-instant input.
    """

    road_class: str = "C"
    speed_m_s: float = 23.56 / 3.6
    wheelbase_m: float | None = None

    def rear_delay_s(self, model: Model) -> float:
        if self.wheelbase_m is not None:
            return self.wheelbase_m / self.speed_m_s
        return InputTransform(model).rear_delay(self.speed_m_s) or 0.0

    def psd(self, f: np.ndarray) -> np.ndarray:
        """Road displacement PSD in time [m^2/Hz] at temporal frequency f."""
        if self.road_class not in ISO8608_GD0:
            raise MotoVibError(f"road class: got {self.road_class!r}, expected one of {sorted(ISO8608_GD0)}")
        return ISO8608_GD0[self.road_class] * 0.1**2 * self.speed_m_s / f**2


NETLIST_KINDS = ("k", "c", "m")


def _effect_parameter(model: Model, name: str) -> tuple[int, str] | None:
    """``(index in model.effects, field)`` of an effect parameter name, None for a netlist name."""
    label, dot, field = name.rpartition(".")
    if not dot:
        return None
    for i, e in enumerate(model.effects):
        if e.label == label and field in e.PARAMETERS:
            return i, field
    raise UnknownNameError(f"parameter {name!r}: no effect {label!r} with a parameter {field!r}; effect parameters are "
                           f"{', '.join(effect_parameter_names(model)) or 'none'}")


def effect_parameter_names(model: Model) -> list[str]:
    """The parameters of the model's linear and element effects (those a frequency response sees)."""
    return [f"{e.label}.{k}" for e in model.effects if e.stage in (Stage.LINEAR, Stage.ELEMENT)
            for k in e.free_parameters()]


def netlist_parameter_names(model: Model) -> list[str]:
    """``k:<element>``, ``c:<element>`` of every element, then ``m:<node>`` of every node (the netlist's order)."""
    return [f"{q}:{e.name}" for e in model.elements for q in ("k", "c")] + [f"m:{n.name}" for n in model.nodes]


def parameter_names(model: Model) -> list[str]:
    return netlist_parameter_names(model) + effect_parameter_names(model)


def get_parameter(model: Model, name: str) -> float:
    eff = _effect_parameter(model, name)
    if eff is not None:
        return float(getattr(model.effects[eff[0]], eff[1]))
    kind, _, target = name.partition(":")
    if kind == "k":
        return model.element(target).stiffness
    if kind == "c":
        return model.element(target).damping
    if kind == "m":
        return float(model.masses[model.node_index(target)])
    raise UnknownNameError(f"parameter {name!r}: expected k:<element>, c:<element>, m:<node> or <effect>.<parameter>")


def set_parameter(model: Model, name: str, value: float) -> Model:
    eff = _effect_parameter(model, name)
    if eff is not None:
        effects = list(model.effects)
        effects[eff[0]] = replace(effects[eff[0]], **{eff[1]: float(value)})
        return replace(model, effects=tuple(effects))
    kind, _, target = name.partition(":")
    if kind == "k":
        return model.with_element(target, stiffness=value)
    if kind == "c":
        return model.with_element(target, damping=value)
    if kind == "m":
        return model.with_mass(target, value)
    raise UnknownNameError(f"parameter {name!r}: expected k:<element>, c:<element>, m:<node> or <effect>.<parameter>")


def _realised_vector(model: Model) -> np.ndarray:
    lin = equivalent_linear(model).model
    return np.array([x for e in lin.elements for x in (e.stiffness, e.damping)] + list(lin.masses))


def _realisation_jacobian(model: Model, params: Sequence[str]) -> np.ndarray:
    """d(realised k, c, m) / d(params): identity columns for a netlist parameter of a model without
    linear or element effects, else central differences of the realisation (linear or polynomial maps)."""
    realised = netlist_parameter_names(model)
    maps = any(e.stage in (Stage.LINEAR, Stage.ELEMENT) for e in model.effects)
    J = np.zeros((len(realised), len(params)))
    for j, p in enumerate(params):
        if not maps and p in realised:
            J[realised.index(p), j] = 1.0
            continue
        x = get_parameter(model, p)
        h = 1e-6 * max(abs(x), 1e-9)
        J[:, j] = (_realised_vector(set_parameter(model, p, x + h)) - _realised_vector(set_parameter(model, p, x - h))
                   ) / (2 * h)
    return J


def _responses(model: Model, f: np.ndarray, params: Sequence[str], weights: np.ndarray):
    """Z (N, n) per unit Z0 and dZ/dp (N, n, P) for every parameter of ``model``'s own netlist (a linear
    netlist without effects: the realised one)."""
    mats = assemble(model)
    n = mats.M.shape[0]
    idx = {name: i for i, name in enumerate(model.node_names)}
    inp = {name: j for j, name in enumerate(model.input_names)}
    s = 1j * 2 * np.pi * f
    w = np.broadcast_to(weights, (f.size, len(model.inputs)))
    imp, Z = impedance_solve(mats, f, w)
    rhs = np.zeros((f.size, n, len(params)), dtype=complex)
    for p, name in enumerate(params):
        kind, _, target = name.partition(":")
        if kind == "m":
            i = idx[target]
            rhs[:, i, p] = -(s**2) * Z[:, i]
            continue
        e = model.element(target)
        factor = np.ones_like(s) if kind == "k" else s
        a = idx[e.a]
        if e.b in idx:
            b = idx[e.b]
            rel = Z[:, a] - Z[:, b]
            rhs[:, a, p] = -factor * rel
            rhs[:, b, p] = factor * rel
        else:
            rhs[:, a, p] = factor * (w[:, inp[e.b]] - Z[:, a])  # dF - dImp Z for a road element
    dZ = np.linalg.solve(imp, rhs)
    return Z, dZ


def _dabs(x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """d|x| = Re(conj(x) dx) / |x| (broadcast over a trailing parameter axis)."""
    return np.real(np.conj(x)[..., None] * dx) / np.abs(x)[..., None]


def metric_and_gradient(model: Model, metric: str, params: Sequence[str], ride: RoadExcitation | None = None,
                        f_grid: np.ndarray | None = None) -> tuple[float, np.ndarray]:
    """Value of ``metric`` and its derivative with respect to each parameter (physical units).

    The metric is that of the model's realisation (its equivalent linear netlist, see
    :mod:`moto_vib_ros.model.realisation`); ``params`` may name netlist and effect parameters.
    """
    ride = ride or RoadExcitation()
    params = list(params)
    for p in params:
        get_parameter(model, p)  # an unknown name fails here, before any work
    J = _realisation_jacobian(model, params)
    tau = ride.rear_delay_s(model)
    lin = equivalent_linear(model).model
    realised = netlist_parameter_names(lin)
    used = [r for r, row in zip(realised, J, strict=True) if np.any(row != 0)]
    value, g = _realised_metric(lin, metric, used, ride, tau, f_grid)
    rows = [realised.index(r) for r in used]
    return value, (g @ J[rows] if rows else np.zeros(len(params)))


# Long: the metric and its adjoint gradient share every intermediate of one frequency sweep.
def _realised_metric(model: Model, metric: str, params: Sequence[str], ride: RoadExcitation, tau: float,
                     f_grid: np.ndarray | None) -> tuple[float, np.ndarray]:
    """:func:`metric_and_gradient` for a linear netlist without effects and its own parameters."""
    seat, head = model.node_index(model.seat), model.node_index(model.head)
    rider = [model.node_index(r) for r in model.rider]
    ones = np.ones(len(model.inputs))
    if metric in ("sth_peak", "am_peak", "sth_peak_hz"):
        f = np.geomspace(0.3, 30, 600) if f_grid is None else f_grid
        Z, _ = _responses(model, f, [], ones)
        quantity = "sth" if metric != "am_peak" else "am"

        def value(Zv: np.ndarray) -> np.ndarray:
            if quantity == "sth":
                return Zv[:, head] / Zv[:, seat]
            return (Zv[:, rider] @ model.masses[rider]) / Zv[:, seat]

        mag = np.abs(value(Z))
        i = int(np.argmax(mag))
        lo, hi = f[max(i - 1, 0)], f[min(i + 1, f.size - 1)]
        def neg_mag(x: float) -> float:
            return -float(np.abs(value(_responses(model, np.array([x]), [], ones)[0]))[0])

        from scipy import optimize  # here, not at the top: the command line imports METRICS only

        f_star = optimize.minimize_scalar(neg_mag, bounds=(lo, hi), method="bounded", options={"xatol": 1e-9}).x

        def grad_at(fv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            Zf, dZf = _responses(model, fv, params, ones)
            v = value(Zf)
            if quantity == "sth":
                zs = Zf[:, seat, None]
                dv = (dZf[:, head, :] * zs - Zf[:, head, None] * dZf[:, seat, :]) / zs**2
            else:
                num = Zf[:, rider] @ model.masses[rider]
                dnum = np.einsum("fkp,k->fp", dZf[:, rider, :], model.masses[rider])
                for p, name in enumerate(params):  # AM also depends on the rider masses directly
                    kind, _, target = name.partition(":")
                    if kind == "m" and model.node_index(target) in rider:
                        dnum[:, p] += Zf[:, model.node_index(target)]
                dv = (dnum * Zf[:, seat, None] - num[:, None] * dZf[:, seat, :]) / Zf[:, seat, None] ** 2
            return np.abs(v), _dabs(v, dv)

        if metric != "sth_peak_hz":
            m, g = grad_at(np.array([f_star]))
            return float(m[0]), g[0]
        h = 1e-3 * f_star  # implicit function: df*/dp = -(d2|S|/df dp) / (d2|S|/df2)
        m3, g3 = grad_at(np.array([f_star - h, f_star, f_star + h]))
        d2f = (m3[2] - 2 * m3[1] + m3[0]) / h**2
        d2fp = (g3[2] - g3[0]) / (2 * h)
        return float(f_star), -d2fp / d2f
    if metric in ("seat_aw", "head_aw"):
        f = np.geomspace(0.5, 80, 800) if f_grid is None else f_grid
        w = np.ones((f.size, len(model.inputs)), dtype=complex)
        if len(model.inputs) >= 2:
            w[:, 1] = np.exp(-1j * 2 * np.pi * f * tau)
        Z, dZ = _responses(model, f, params, w)
        node = seat if metric == "seat_aw" else head
        om2 = (2 * np.pi * f) ** 2
        from moto_vib_ros.dsp.iso2631 import weighting_response

        wk2 = np.abs(weighting_response(f, "Wk")) ** 2
        dens = wk2 * om2**2 * ride.psd(f)
        integrand = dens * np.abs(Z[:, node]) ** 2
        dintegrand = dens[:, None] * 2 * np.real(np.conj(Z[:, node])[:, None] * dZ[:, node, :])
        a2 = np.trapezoid(integrand, f)
        da2 = np.trapezoid(dintegrand, f, axis=0)
        aw = float(np.sqrt(a2))
        return aw, da2 / (2 * aw)
    raise MotoVibError(f"metric: got {metric!r}, expected one of {METRICS}")


def elasticities(model: Model, metric: str, params: Sequence[str] | None = None,
                 ride: RoadExcitation | None = None) -> list[tuple[str, float, float]]:
    """(parameter, elasticity (dM/dp) p/M, value) ranked by |elasticity|, largest first."""
    params = list(params or parameter_names(model))
    m, g = metric_and_gradient(model, metric, params, ride)
    values = np.array([get_parameter(model, p) for p in params])
    e = g * values / m
    order = np.argsort(-np.abs(e))
    return [(params[i], float(e[i]), float(values[i])) for i in order]


@dataclass(frozen=True)
class OptimisationResult:
    model: Model
    before: float
    after: float
    parameters: dict[str, tuple[float, float]]  # name: (before, after)
    success: bool
    message: str


def optimise(model: Model, metric: str, params: Sequence[str], bounds: Sequence[tuple[float, float]],
             ride: RoadExcitation | None = None) -> OptimisationResult:
    """Minimise ``metric`` over ``params`` within ``bounds`` (physical units), L-BFGS-B with the
    analytic gradient, in variables scaled by the starting values."""
    if len(bounds) != len(params):
        raise MotoVibError(f"bounds: expected one (low, high) per parameter ({len(params)}), got {len(bounds)}")
    p0 = np.array([get_parameter(model, p) for p in params])
    for name, v, (lo, hi) in zip(params, p0, bounds, strict=True):
        if not (0 <= lo <= hi):
            raise MotoVibError(f"bounds for {name}: expected 0 <= low <= high, got ({lo}, {hi})")
        if not lo <= v <= hi:
            raise MotoVibError(f"bounds for {name}: the starting value {v} is outside ({lo}, {hi})")
    scale = np.where(p0 > 0, p0, 1.0)

    def build(x: np.ndarray) -> Model:
        m = model
        for name, xv, sc in zip(params, x, scale, strict=True):
            m = set_parameter(m, name, float(xv * sc))
        return m

    def fun(x: np.ndarray) -> tuple[float, np.ndarray]:
        val, g = metric_and_gradient(build(x), metric, params, ride)
        return val, g * scale

    from scipy import optimize

    before = fun(p0 / scale)[0]
    res = optimize.minimize(fun, p0 / scale, jac=True, method="L-BFGS-B",
                            bounds=[(lo / s, hi / s) for (lo, hi), s in zip(bounds, scale, strict=True)])
    best = build(res.x)
    after = metric_and_gradient(best, metric, params, ride)[0]
    out = {name: (float(v0), float(get_parameter(best, name))) for name, v0 in zip(params, p0, strict=True)}
    return OptimisationResult(replace(best, name=f"{model.name}_optimised_{metric}"), float(before), float(after),
                              out, bool(res.success), str(res.message))
