"""Integrating a model with its effects: the linear part exact, element effects as state-dependent forces.

The linear netlist (with :class:`~moto_vib_ros.effects.RiderMassScale` applied) is realised as a state
space with extra force inputs (:func:`~moto_vib_ros.statespace.road_state_space` ``node_forces``):
one per engine harmonic (an exogenous, known input) and one per element carrying an element effect.
The element inputs are fed back: at each (sub)step the element's elongation ``e`` and rate ``de/dt``
are read from the state and the extra tension ``g(e, de/dt)`` is evaluated; one predictor-corrector
pass per step (Heun-like) treats it as a first-order-hold input like the others: the step is taken
with ``g`` held, ``g`` is evaluated at the predicted end state, and the step is corrected for the ramp
from one to the other (``B1 (g_end - g)``). The linear part's step stays the exact FOH one. (A held
``g`` alone lags by half a step: for a stiff progressive spring in the rider's tissue that cost 15 %
of its ``d0``; the ramp takes it to 4 %, see test/test_effects.py.)
Steps longer than ``max_step_s`` are split into sub-steps with the inputs interpolated linearly (which
is what first-order hold assumes anyway, so the linear part stays exact).

Extra tension per effect (element ``k``, ``c`` from the netlist):

* asymmetric damping: ``g = (c_dir - c) de/dt``, ``c_dir = c_compression`` if ``de/dt < 0`` else ``c_rebound``;
* progressive stiffness: ``g = k e^3 / d0^2`` (so that the spring carries ``k e (1 + (e/d0)^2)``);
* Coulomb friction: ``g = F tanh((de/dt) / v_s)``, a smooth sign with ``v_s`` the larger of 1 mm/s and
  ``F h / m`` (``m`` the lighter end mass), so the force cannot overshoot within one step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from .effects import (
    ELEMENT_EFFECTS,
    AsymmetricDamping,
    CoulombFriction,
    Effect,
    EngineHarmonic,
    ProgressiveStiffness,
    RiderMassScale,
    SensorTimeOffset,
    WheelbaseDelay,
)
from .model import Model
from .simulate import SimulationResult, StepLengthCache, _initial_state, simulate
from .statespace import (
    DiscreteFOH,
    ModalForm,
    ModalStepper,
    StateSpace,
    discretize_foh_by,
    free_nodes_for,
    prescribed_motion_state_space,
    road_state_space,
)

DEFAULT_MAX_STEP_S = 1.0 / 400.0  # longest sub-step with element effects: 8 per period at 50 Hz
COULOMB_V_MIN = 1e-3  # m/s, smallest regularisation velocity of the smooth sign
REALISATIONS = ("road", "imu_seat")


def linear_part(model: Model) -> Model:
    """The netlist the integrators realise exactly: rider masses scaled, no effects."""
    scale = next((e.scale for e in model.effects if isinstance(e, RiderMassScale)), 1.0)
    nodes = tuple(replace(n, mass=n.mass * scale) if n.name in model.rider else n for n in model.nodes)
    return replace(model, nodes=nodes, effects=())


def equivalent_linear_model(model: Model) -> Model:
    """For frequency responses: :func:`linear_part`, with asymmetric damping as its mean."""
    lin = linear_part(model)
    for e in model.effects:
        if isinstance(e, AsymmetricDamping):
            lin = lin.with_element(e.element, damping=0.5 * (e.c_compression + e.c_rebound))
    return lin


def wheelbase_delay(model: Model) -> WheelbaseDelay | None:
    return next((e for e in model.effects if isinstance(e, WheelbaseDelay)), None)


def stamp_offsets(model: Model) -> dict[str, float]:
    """``{topic: offset_s}``: subtract from the topic's stamps to get the true sample time."""
    out: dict[str, float] = {}
    for e in model.effects:
        if isinstance(e, SensorTimeOffset):
            out[e.topic] = out.get(e.topic, 0.0) + e.offset_s
    return out


def element_ends(model: Model, element: str) -> tuple[str, str]:
    """``(lower, upper)`` of an element: as listed, except that a road input is always the lower end."""
    el = model.element(element)
    return (el.b, el.a) if el.b in model.input_names else (el.a, el.b)


@dataclass
class _ElementLaw:
    """The extra tension of the effects on one element."""

    element: str
    stiffness: float
    damping: float
    min_mass: float
    effects: tuple[Effect, ...]

    def stable_step(self) -> float:
        """Longest sub-step [s] for which the extra force, held over it, stays stable and accurate.

        Asymmetric damping: the extra damping ``dc`` cannot overshoot, ``h <= m / dc`` (``h dc / m`` = 1,
        half the predictor-corrector's real-axis stability limit of 2).
        Progressive stiffness: its tangent stiffness ``3 k (e/d0)^2`` is 12 k at ``e = 2 d0``; the
        held spring force lags by ``h/2``, so ``h <= 0.25 / sqrt(12 k / m)`` (a quarter radian of that
        stiffness's period per step). ``m`` is the lighter end's mass.
        """
        h = math.inf
        for e in self.effects:
            if isinstance(e, AsymmetricDamping):
                extra = max(abs(e.c_compression - self.damping), abs(e.c_rebound - self.damping))
                if extra > 0:
                    h = min(h, 1.0 * self.min_mass / extra)
            elif isinstance(e, ProgressiveStiffness) and self.stiffness > 0:
                h = min(h, 0.25 / math.sqrt(12.0 * self.stiffness / self.min_mass))
        return h

    def at_step(self, h: float) -> Callable[[float, float], float]:
        """``tension(e, v)`` for a fixed sub-step ``h``, as one closure (built once per step length)."""
        parts = [self._effect_tension(eff, h) for eff in self.effects]
        if len(parts) == 1:
            return parts[0]
        return lambda e, v: sum(part(e, v) for part in parts)

    def _effect_tension(self, eff: Effect, h: float) -> Callable[[float, float], float]:
        if isinstance(eff, AsymmetricDamping):
            dc, dr = eff.c_compression - self.damping, eff.c_rebound - self.damping
            return lambda e, v: (dc if v < 0 else dr) * v
        if isinstance(eff, ProgressiveStiffness):
            kp = self.stiffness / (eff.d0_m * eff.d0_m)
            return lambda e, v: kp * e * e * e
        if isinstance(eff, CoulombFriction):
            f, vs = eff.force_n, max(COULOMB_V_MIN, eff.force_n * h / self.min_mass)
            return lambda e, v: f * math.tanh(v / vs)
        raise TypeError(f"{eff.name} is not an element effect")


class EffectRealisation:
    """A model with effects as a state space with force inputs, and the feedback laws.

    Parameters
    ----------
    model : Model
    realisation : 'road' | 'imu_seat'
        Driven by the road displacements, or by the seat's dynamic acceleration (rider chain).
    outputs : names, optional
        Outputs of the state space to keep (default all).

    The inputs of :attr:`ss` are the driving inputs, then one ``force.harmonic<i>`` per engine harmonic,
    then one ``force.element.<name>`` per element with effects (the fed-back extra tension).
    """

    def __init__(self, model: Model, realisation: str = "road", outputs: Sequence[str] | None = None) -> None:
        if realisation not in REALISATIONS:
            raise ValueError(f"realisation: got {realisation!r}, expected one of {REALISATIONS}")
        self.model = model
        base = linear_part(model)
        n = len(base.nodes)
        free = set(free_nodes_for(base, [base.seat])) if realisation == "imu_seat" else set(base.node_names)
        forces: list[tuple[str, np.ndarray]] = []
        self.harmonics: list[EngineHarmonic] = []
        for e in model.effects:
            if isinstance(e, EngineHarmonic) and e.node in free:
                vec = np.zeros(n)
                vec[base.node_index(e.node)] = 1.0
                forces.append((f"harmonic{len(self.harmonics)}", vec))
                self.harmonics.append(e)
        self.laws: list[_ElementLaw] = []
        by_element: dict[str, list[Effect]] = {}
        for e in model.effects:
            if isinstance(e, ELEMENT_EFFECTS):
                by_element.setdefault(e.element, []).append(e)
        ends: list[tuple[str, str]] = []
        for name, effs in by_element.items():
            lower, upper = element_ends(base, name)
            if realisation == "imu_seat" and upper not in free and lower not in free:
                continue  # a motorcycle element: the measured seat motion already contains its effect
            vec = np.zeros(n)
            vec[base.node_index(upper)] -= 1.0  # tension pulls the upper end down ...
            if lower in base.node_names:
                vec[base.node_index(lower)] += 1.0  # ... and the lower end up
            el = base.element(name)
            masses = [base.masses[base.node_index(x)] for x in (lower, upper) if x in base.node_names]
            forces.append((f"element.{name}", vec))
            self.laws.append(_ElementLaw(name, el.stiffness, el.damping, min(masses), tuple(effs)))
            ends.append((lower, upper))
        if realisation == "road":
            full = road_state_space(base, forces)
            self.n_drive = len(base.inputs)
        else:
            full = prescribed_motion_state_space(base, [base.seat], node_forces=forces)
            self.n_drive = 1
        self.ss = full.select_outputs(outputs)
        self.realisation = realisation
        m = full.n_inputs
        # Kinematics: rows [e_0..e_L, v_0..v_L] = Kc x + Kd U + Ke U'
        L = len(self.laws)
        self.Kc = np.zeros((2 * L, full.n_states))
        self.Kd = np.zeros((2 * L, m))
        self.Ke = np.zeros((2 * L, m))
        disp, vel = ("disp", "vel") if realisation == "road" else ("rel_disp", "rel_vel")
        for i, (lower, upper) in enumerate(ends):
            for row, q in ((i, disp), (L + i, vel)):
                for node, sign in ((upper, 1.0), (lower, -1.0)):
                    name = f"{q}.{node}"
                    if name in full.output_names:
                        j = full.output_names.index(name)
                        self.Kc[row] += sign * full.C[j]
                        self.Kd[row] += sign * full.D[j]
                        self.Ke[row] += sign * full.E[j]
                    elif node in base.input_names:  # the road end: e = z - u, de/dt = z' - u'
                        col = base.input_names.index(node)
                        (self.Kd if q == disp else self.Ke)[row, col] += sign
                    # a driven node has zero relative motion: contributes nothing
        self.law_columns = np.arange(m - L, m)
        stable = min((law.stable_step() for law in self.laws), default=math.inf)
        self._stable_step = stable

    @property
    def has_feedback(self) -> bool:
        return bool(self.laws)

    @property
    def is_linear(self) -> bool:
        return not self.laws and not self.harmonics

    def substeps(self, dt: float, max_step_s: float) -> int:
        """Sub-steps per sample interval ``dt`` (1 without element effects or harmonics)."""
        if self.is_linear:
            return 1
        h = min(max_step_s, self._stable_step)
        return max(1, math.ceil(dt / h - 1e-9))

    def full_inputs(self, t: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Driving inputs ``u`` (N, n_drive) -> all inputs (harmonic forces filled, element forces 0)."""
        u = np.asarray(u, float).reshape(len(t), self.n_drive)
        cols = [u] + [np.asarray(h.force(t))[:, None] for h in self.harmonics]
        cols.append(np.zeros((len(t), len(self.laws))))
        return np.hstack(cols)


def _check(t: np.ndarray, u: np.ndarray, n_drive: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, float)
    u = np.asarray(u, float)
    if u.ndim == 1:
        u = u[:, None]
    if t.ndim != 1 or t.size < 2 or u.shape != (t.size, n_drive):
        raise ValueError(f"t, u: expected shapes (N,) and (N, {n_drive}) with N >= 2, got {t.shape}, {u.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(u))):
        raise ValueError("t, u: expected finite values (found NaN or Inf)")
    if np.any(np.diff(t) <= 0):
        raise ValueError("t: expected strictly increasing sample times")
    return t, u


def simulate_model(model: Model, t: np.ndarray, u: np.ndarray, outputs: Sequence[str] | None = None,
                   realisation: str = "road", max_step_s: float = DEFAULT_MAX_STEP_S,
                   x0: str | np.ndarray | None = "rest") -> SimulationResult:
    """Simulate ``model`` with its force effects on a uniform time grid ``t`` [s].

    ``u`` holds the driving inputs (road displacements [m] for ``'road'``, or the seat's dynamic
    acceleration [m/s^2] for ``'imu_seat'``). Input transformations (wheelbase delay, stamp offsets)
    are the caller's: see :func:`road_inputs`. Without element effects or harmonics this is exactly
    :func:`~moto_vib_ros.simulate.simulate`.
    """
    real = EffectRealisation(model, realisation, outputs)
    t, u = _check(t, u, real.n_drive)
    if real.is_linear:
        return simulate(real.ss, t, real.full_inputs(t, u), x0=x0)
    dt = float(np.median(np.diff(t)))
    if np.max(np.abs(np.diff(t) - dt)) > 1e-6 * dt:
        raise ValueError("t: simulate_model with effects needs a uniform grid; use EffectStepper for irregular stamps")
    nsub = real.substeps(dt, max_step_s)
    tf = t[0] + np.arange((t.size - 1) * nsub + 1) * (dt / nsub)
    uf = np.column_stack([np.interp(tf, t, u[:, j]) for j in range(u.shape[1])])  # FOH: exact
    U = real.full_inputs(tf, uf)
    x_init = _initial_state(real.ss, U[0], x0)
    if not real.has_feedback:
        res = simulate(real.ss, tf, U, x0=x_init)
        return SimulationResult(t, res.y[::nsub], res.output_names, res.final_state)
    return _simulate_feedback(real, t, tf, U, nsub, x_init)


def _simulate_feedback(real: EffectRealisation, t: np.ndarray, tf: np.ndarray, U: np.ndarray, nsub: int,
                       x_init: np.ndarray) -> SimulationResult:
    ss = real.ss
    h = float(tf[1] - tf[0])
    modal = ModalForm.of(ss)
    d: DiscreteFOH = discretize_foh_by(ss, h, modal)
    cols = real.law_columns
    L = len(real.laws)
    n = ss.n_states
    Bg = d.B0[:, cols] + d.B1[:, cols]  # the held tension acts over the whole step
    dU = np.vstack([np.zeros((1, U.shape[1])), np.diff(U, axis=0) / h])
    kin_u = U @ real.Kd.T + dU @ real.Ke.T  # (Nf, 2L): the inputs' part of e and de/dt
    Kc = real.Kc
    # One product per sub-step gives the next state and its element kinematics together:
    # [x'; kin'] = [Ad; Kc Ad] x + [drive; Kc drive + kin_u'] + [Bg; Kc Bg] g
    AK = np.vstack([d.Ad, Kc @ d.Ad])
    BK = np.vstack([Bg, Kc @ Bg])
    BK1 = np.vstack([d.B1[:, cols], Kc @ d.B1[:, cols]])
    laws = [law.at_step(h) for law in real.laws]
    Nf = tf.size
    G = np.zeros((Nf, L))
    X = np.empty((t.size, n))
    x = x_init.copy()
    kin = (Kc @ x + kin_u[0]).tolist()
    g = np.array([laws[i](kin[i], kin[L + i]) for i in range(L)])
    chunk = 1 << 14
    for start in range(0, Nf, chunk):
        stop = min(Nf, start + chunk)
        drive = U[start:stop] @ d.B0.T
        drive[:-1] += U[start + 1 : stop] @ d.B1.T
        if stop < Nf:
            drive[-1] += U[stop] @ d.B1.T
        nxt = np.minimum(np.arange(start + 1, stop + 1), Nf - 1)
        P = np.hstack([drive, drive @ Kc.T + kin_u[nxt]])
        for k in range(start, stop):
            G[k] = g
            if k % nsub == 0:
                X[k // nsub] = x
            if k == Nf - 1:
                break
            w = AK @ x
            w += P[k - start]
            w += BK @ g  # predictor: the tension held over the step
            kin = w[n:].tolist()
            gp = np.array([laws[i](kin[i], kin[L + i]) for i in range(L)])
            w += BK1 @ (gp - g)  # corrector: the tension ramps from g to its predicted end value (FOH)
            x = w[:n]
            kin = w[n:].tolist()
            g = np.array([laws[i](kin[i], kin[L + i]) for i in range(L)])
    Ucoarse = U[::nsub].copy()
    Ucoarse[:, cols] = G[::nsub]
    dUc = dU[::nsub]  # the slope of the sub-step ending at each sample (left limit, as FOH outputs)
    y = X @ ss.C.T + Ucoarse @ ss.D.T + dUc @ ss.E.T
    return SimulationResult(t, y, ss.output_names, x.copy())


class EffectStepper:
    """Sample-by-sample integration of a model with effects, for the live node (any, irregular ``dt``).

    Same interface as :class:`~moto_vib_ros.simulate.StreamingSimulator`: ``reset(t0, u0)``,
    ``step(t, u)`` -> outputs. ``u`` holds the driving inputs only.
    """

    def __init__(self, model: Model, realisation: str = "road", outputs: Sequence[str] | None = None,
                 max_step_s: float = DEFAULT_MAX_STEP_S, cache_size: int = 64,
                 dt_resolution: float = 1e-9) -> None:
        self.real = EffectRealisation(model, realisation, outputs)
        self.ss: StateSpace = self.real.ss
        self.output_names = self.ss.output_names
        self.max_step_s = float(max_step_s)
        modal = ModalForm.of(self.ss)
        # A sub-step length that recurs has its matrices cached; jittered ones step mode by mode.
        self._modal = modal
        self._modal_stepper = None if modal is None else ModalStepper(modal, np.zeros((0, self.ss.n_states)))
        self._discrete = StepLengthCache(self._discretize, cache_size, dt_resolution, always_build=modal is None)
        self._x = np.zeros(self.ss.n_states)
        self._U = np.zeros(self.ss.n_inputs)
        self._g = np.zeros(len(self.real.laws))
        self._t: float | None = None

    @property
    def time(self) -> float | None:
        return self._t

    @property
    def state(self) -> np.ndarray:
        return self._x

    def _full(self, t: float, u: np.ndarray) -> np.ndarray:
        U = np.zeros(self.ss.n_inputs)
        nd = self.real.n_drive
        U[:nd] = u
        for i, hmc in enumerate(self.real.harmonics):
            U[nd + i] = float(hmc.force(t))
        return U

    def _tensions(self, x: np.ndarray, U: np.ndarray, dU: np.ndarray,
                  laws: list[Callable[[float, float], float]]) -> np.ndarray:
        """The extra tensions for state ``x``; ``laws``: each element's law at this sub-step length."""
        r = self.real
        L = len(laws)
        if not L:
            return self._g
        kin = (r.Kc @ x + r.Kd @ U + r.Ke @ dU).tolist()
        return np.array([law(kin[i], kin[L + i]) for i, law in enumerate(laws)])

    def _outputs(self, x: np.ndarray, U: np.ndarray, dU: np.ndarray) -> np.ndarray:
        U = U.copy()
        U[self.real.law_columns] = self._g
        return self.ss.C @ x + self.ss.D @ U + self.ss.E @ dU

    def reset(self, t0: float, u0: Sequence[float] | np.ndarray, x0: str | np.ndarray | None = "rest") -> np.ndarray:
        U = self._full(t0, np.asarray(u0, float).reshape(self.real.n_drive))
        self._x = _initial_state(self.ss, U, x0)
        self._U = U
        self._t = float(t0)
        zero = np.zeros_like(U)
        self._g = self._tensions(self._x, U, zero, [law.at_step(self.max_step_s) for law in self.real.laws])
        return self._outputs(self._x, U, zero)

    def _discretize(self, h: float) -> tuple[DiscreteFOH, np.ndarray, np.ndarray]:
        d = discretize_foh_by(self.ss, h, self._modal)
        cols = self.real.law_columns
        return d, d.B0[:, cols] + d.B1[:, cols], d.B1[:, cols]

    def _substep(self, x: np.ndarray, Ua: np.ndarray, Ub: np.ndarray, dU: np.ndarray, h: float,
                 d: tuple[DiscreteFOH, np.ndarray, np.ndarray] | None,
                 laws: list[Callable[[float, float], float]]) -> np.ndarray:
        """One FOH sub-step with the tension held at ``self._g``, then the corrector (tension ramped to
        its predicted end value): cached matrices ``d``, or mode by mode when None."""
        if d is not None:
            D, Bg, B1g = d
            x = D.Ad @ x + D.B0 @ Ua + D.B1 @ Ub + Bg @ self._g  # predictor: tension held
            if laws:  # corrector: the tension ramps to its predicted end value (FOH)
                x = x + B1g @ (self._tensions(x, Ub, dU, laws) - self._g)
        else:
            assert self._modal_stepper is not None
            cols = self.real.law_columns
            Ua_g, Ub_g = Ua.copy(), Ub.copy()
            Ua_g[cols] = Ub_g[cols] = self._g
            x = self._modal_stepper.advance(np.concatenate([x, Ua_g, Ub_g]), h)
            if laws:
                dg = np.zeros_like(Ub)
                dg[cols] = self._tensions(x, Ub, dU, laws) - self._g
                x = x + self._modal_stepper.end_input_response(dg)
        self._g = self._tensions(x, Ub, dU, laws)
        return x

    def step(self, t: float, u: Sequence[float] | np.ndarray) -> np.ndarray:
        if self._t is None:
            return self.reset(t, u)
        dt = t - self._t
        if not dt > 0:
            raise ValueError(f"t: expected a time after {self._t!r} s, got {t!r}")
        u = np.asarray(u, float).reshape(self.real.n_drive)
        nsub = self.real.substeps(dt, self.max_step_s)
        h = dt / nsub
        d = self._discrete.get(h)
        laws = [law.at_step(h) for law in self.real.laws]  # once a sample: every sub-step has length h
        u_prev = self._U[: self.real.n_drive].copy()
        x, Ua = self._x, self._U
        for j in range(1, nsub + 1):
            Ub = self._full(self._t + j * h, u_prev + (u - u_prev) * (j / nsub))
            dU = (Ub - Ua) / h
            x = self._substep(x, Ua, Ub, dU, h, d, laws)
            Ua = Ub
        self._x, self._U, self._t = x, Ua, float(t)
        return self._outputs(x, Ua, dU)


def delayed_rear(t: np.ndarray, front: np.ndarray, delay_s: float | np.ndarray) -> np.ndarray:
    """The rear road: the front profile ``delay_s`` earlier (the first value before the recording)."""
    return np.interp(np.asarray(t) - delay_s, t, front)

