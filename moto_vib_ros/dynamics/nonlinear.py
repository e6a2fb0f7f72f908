"""Integrating a model with its effects: the linear part exact, element effects as state-dependent forces.

The linear part of the model (:func:`~moto_vib_ros.model.realisation.linear_part`) is realised as a state
space with extra force inputs (:func:`~moto_vib_ros.dynamics.statespace.mode_state_space` ``node_forces``):
one per ``source`` effect (an exogenous, known input) and one per element carrying ``element`` effects.
The element inputs are fed back: at each (sub)step the element's elongation ``e`` and rate ``de/dt``
are read from the state and the extra tension ``g(e, de/dt)`` is evaluated; one predictor-corrector
pass per step (Heun-like) treats it as a first-order-hold input like the others: the step is taken
with ``g`` held, ``g`` is evaluated at the predicted end state, and the step is corrected for the ramp
from one to the other (``B1 (g_end - g)``). The linear part's step stays the exact FOH one. (A held
``g`` alone lags by half a step: for a stiff progressive spring in the rider's tissue that cost 15 %
of its ``d0``; the ramp takes it to 4 %, see test/dynamics/test_nonlinear.py.)
Steps longer than ``max_step_s`` are split into sub-steps with the inputs interpolated linearly (which
is what first-order hold assumes anyway, so the linear part stays exact).

Each effect's extra tension is its own (:meth:`Effect.element_law <moto_vib_ros.model.effects.Effect.element_law>`).
"""

# Over 400 lines: the element laws' feedback loop and its batch form must step alike.
from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from moto_vib_ros.dynamics import feedback_compiled
from moto_vib_ros.dynamics.simulate import (
    SimulationResult,
    StepLengthCache,
    _initial_state,
    check_inputs,
    finer_grid,
    simulate,
    uniform_step,
)
from moto_vib_ros.dynamics.statespace import (
    DiscreteFOH,
    ModalForm,
    ModalStepper,
    StateSpace,
    discretize_foh_by,
    driving_nodes,
    free_nodes_for,
    mode_state_space,
)
from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.model.effects import Stage
from moto_vib_ros.model.netlist import Model
from moto_vib_ros.model.realisation import InputTransform, element_ends, element_laws, linear_part
from moto_vib_ros.model.regimes import regime_starts, regimes

DEFAULT_MAX_STEP_S = 1.0 / 400.0  # longest sub-step with element effects: 8 per period at 50 Hz
REALISATIONS = ("road", "imu_seat")


def element_tension_input(model: Model, element: str) -> tuple[str, np.ndarray]:
    """The force input ``force.element.<name>`` of one element's extra tension [N]: it pulls the element's
    upper end down and its lower end up (a road end takes no force)."""
    lower, upper = element_ends(model, element)
    vec = np.zeros(len(model.nodes))
    vec[model.node_index(upper)] -= 1.0
    if lower in model.node_names:
        vec[model.node_index(lower)] += 1.0
    return f"element.{element}", vec


class EffectRealisation:
    """A model with effects as a state space with force inputs, and the feedback laws.

    Parameters
    ----------
    model : Model
    realisation : 'road' | 'imu_seat'
        Driven by the road displacements, or by the seat's dynamic acceleration (rider chain).
    outputs : names, optional
        Outputs of the state space to keep (default all).

    The inputs of :attr:`ss` are the driving inputs, then one ``force.source<i>`` per ``source`` effect
    (an exogenous node force), then one ``force.element.<name>`` per element with effects (the fed-back
    extra tension).
    """

    def __init__(self, model: Model, realisation: str = "road", outputs: Sequence[str] | None = None) -> None:
        if realisation not in REALISATIONS:
            raise MotoVibError(f"realisation: got {realisation!r}, expected one of {REALISATIONS}")
        self.model = model
        base = linear_part(model)
        n = len(base.nodes)
        free = (set(free_nodes_for(base, driving_nodes(base, realisation))) if realisation == "imu_seat"
                else set(base.node_names))
        forces: list[tuple[str, np.ndarray]] = []
        self.sources = [e for e in model.effects if e.stage is Stage.SOURCE and e.target in free]
        for i, e in enumerate(self.sources):
            vec = np.zeros(n)
            vec[base.node_index(str(e.target))] = 1.0
            forces.append((f"source{i}", vec))
        # in imu_seat, a motorcycle element's effect is already in the measured seat motion
        self.laws = element_laws(model, lambda lower, upper: realisation == "road" or upper in free or lower in free)
        ends: list[tuple[str, str]] = []
        for law in self.laws:
            forces.append(element_tension_input(base, law.element))
            ends.append(element_ends(base, law.element))
        full = mode_state_space(base, realisation, forces)
        self.n_drive = full.n_inputs - len(forces)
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
        return not self.laws and not self.sources

    def substeps(self, dt: float, max_step_s: float) -> int:
        """Sub-steps per sample interval ``dt`` (1 without element effects or harmonics)."""
        if self.is_linear:
            return 1
        h = min(max_step_s, self._stable_step)
        return max(1, math.ceil(dt / h - 1e-9))

    def full_inputs(self, t: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Driving inputs ``u`` (N, n_drive) -> all inputs (harmonic forces filled, element forces 0)."""
        u = np.asarray(u, float).reshape(len(t), self.n_drive)
        cols = [u] + [np.asarray(src.node_force(t))[:, None] for src in self.sources]
        cols.append(np.zeros((len(t), len(self.laws))))
        return np.hstack(cols)


def simulate_model(model: Model, t: np.ndarray, u: np.ndarray, outputs: Sequence[str] | None = None,
                   realisation: str = "road", max_step_s: float = DEFAULT_MAX_STEP_S,
                   x0: str | np.ndarray | None = "rest", speed_m_s: float | None = None,
                   uniform_grid: bool = False, ride_start_s: float | None = None,
                   u_before: np.ndarray | None = None) -> SimulationResult:
    """Simulate ``model`` with all its effects on a time grid ``t`` [s] (uniform when it has element or
    source effects).

    ``u`` holds the driving inputs: road displacements [m] for ``'road'`` - both wheels ``(N, 2)``, or
    the front only ``(N,)``/``(N, 1)``, when the rear follows from the model's input stage (the front
    delayed by its ``wheelbase_delay`` at ``speed_m_s``, else the same profile at the same instant, as
    the paper) - or the seat's dynamic acceleration [m/s^2] for ``'imu_seat'`` (then those of the nodes joined
    to the rider across the seat, :func:`~moto_vib_ros.dynamics.statespace.across_seat_ends`). Stamp offsets act on
    measured streams before they are put on a grid (:class:`~moto_vib_ros.model.realisation.InputTransform`).
    Without element or source effects this is exactly :func:`~moto_vib_ros.dynamics.simulate.simulate`.
    ``uniform_grid``: ``t`` was built uniform, so uniform to its float resolution counts as uniform.
    A model whose effects change during the ride (:mod:`~moto_vib_ros.model.regimes`) is integrated regime
    by regime, each from the state the one before ends in; ``ride_start_s`` is the time [s] its ``from_s``
    counts from (default ``t[0]``). ``u_before``: the driving inputs one step before ``t[0]``, every column
    of the drive (a rear road too), for an integration continued from ``x0``: the element laws see the
    inputs' slope of the step ending at ``t[0]``, as they would have uninterrupted; without it the inputs
    start at rest.
    """
    if model.timed:
        return _simulate_regimes(model, t, u, outputs, realisation, max_step_s, x0, speed_m_s, uniform_grid,
                                 ride_start_s, u_before)
    real = EffectRealisation(model, realisation, outputs)
    u = np.asarray(u, float)
    if realisation == "road" and real.n_drive == 2 and (u.ndim == 1 or u.shape[1:] == (1,)):
        t_arr = np.asarray(t, float)
        front = u.reshape(-1)
        if front.shape == t_arr.shape:
            u = np.column_stack([front, InputTransform(model).rear_from_front(t_arr, front, speed_m_s)])
    t, u = check_inputs(t, u, real.n_drive)
    if u_before is not None and np.size(u_before) != u.shape[1]:
        raise MotoVibError(f"u_before: {np.size(u_before)} values; expected {u.shape[1]}, one per drive column")
    if real.is_linear:
        return simulate(real.ss, t, real.full_inputs(t, u), x0=x0, uniform_grid=uniform_grid)
    dt = uniform_step(t, float_resolution=uniform_grid, rel_tol=1e-6)
    if dt is None:
        raise MotoVibError("t: simulate_model with effects needs a uniform grid; use EffectStepper for irregular "
                           "stamps")
    nsub = real.substeps(dt, max_step_s)
    tf = finer_grid(t, nsub)
    uf = np.column_stack([np.interp(tf, t, u[:, j]) for j in range(u.shape[1])])  # FOH: exact
    U = real.full_inputs(tf, uf)
    x_init = _initial_state(real.ss, U[0], x0)
    if not real.has_feedback:
        res = simulate(real.ss, tf, U, x0=x_init, uniform_grid=True)
        return SimulationResult(t, res.y[::nsub], res.output_names, res.final_state)
    U_before = None
    if u_before is not None:  # on the last sub-step before t[0] (FOH: the inputs linear over the step)
        u0, ub = uf[0], np.asarray(u_before, float).reshape(-1)
        U_before = real.full_inputs(tf[:1] - dt / nsub, (u0 - (u0 - ub) / nsub)[None, :])[0]
    return _simulate_feedback(real, t, tf, U, nsub, x_init, U_before)


def _simulate_regimes(model: Model, t: np.ndarray, u: np.ndarray, outputs: Sequence[str] | None, realisation: str,
                      max_step_s: float, x0: str | np.ndarray | None, speed_m_s: float | None, uniform_grid: bool,
                      ride_start_s: float | None, u_before: np.ndarray | None) -> SimulationResult:
    """:func:`simulate_model` of each regime in turn. A change acts from the first sample at or after its
    moment: the regime before integrates up to that sample (and gives its output there), and the next one
    starts from the state there, the inputs' slope into it as uninterrupted."""
    parts = regimes(model)
    t = np.asarray(t, float)
    u = np.asarray(u, float)
    if t.ndim != 1 or t.size < 2:
        raise MotoVibError("t: expected at least two sample times")
    if realisation == "road" and (u.ndim == 1 or u.shape[1:] == (1,)) and u.shape[0] == t.size:
        # the rear from the front once, over the whole record (input effects are never timed)
        front = u.reshape(-1)
        u = np.column_stack([front, InputTransform(parts[0].model).rear_from_front(t, front, speed_m_s)])
    firsts = regime_starts(t, float(t[0]) if ride_start_s is None else ride_start_s, parts)
    spans = [(part, a, b) for part, a, b in zip(parts, firsts, [*firsts[1:], t.size], strict=True) if b > a]
    ys: list[np.ndarray] = []
    names: tuple[str, ...] = ()
    state: str | np.ndarray | None = x0
    for i, (part, a, b) in enumerate(spans):
        stop = min(b + 1, t.size)  # through the next regime's first sample, where the change acts
        if i and stop - a < 2:
            break  # the last sample only: its output is the regime's before
        res = simulate_model(part.model, t[a:stop], u[a:stop], outputs, realisation, max_step_s, state, speed_m_s,
                             uniform_grid, u_before=u[a - 1] if i else u_before)
        ys.append(res.y if i == 0 else res.y[1:])
        names, state = res.output_names, res.final_state
    assert isinstance(state, np.ndarray)
    return SimulationResult(t, np.vstack(ys), names, state)


def _simulate_feedback(real: EffectRealisation, t: np.ndarray, tf: np.ndarray, U: np.ndarray, nsub: int,
                       x_init: np.ndarray, U_before: np.ndarray | None = None) -> SimulationResult:
    ss = real.ss
    h = float((tf[-1] - tf[0]) / (tf.size - 1))  # not tf[1] - tf[0]: epoch stamps round a step by 2.4e-7 s
    modal = ModalForm.of(ss)
    d: DiscreteFOH = discretize_foh_by(ss, h, modal)
    cols = real.law_columns
    Bg = d.B0[:, cols] + d.B1[:, cols]  # the held tension acts over the whole step
    first = np.zeros((1, U.shape[1])) if U_before is None else (U[:1] - U_before) / h
    dU = np.vstack([first, np.diff(U, axis=0) / h])
    kin_u = U @ real.Kd.T + dU @ real.Ke.T  # (Nf, 2L): the inputs' part of e and de/dt
    Kc = real.Kc
    # One product per sub-step gives the next state and its element kinematics together:
    # [x'; kin'] = [Ad; Kc Ad] x + [drive; Kc drive + kin_u'] + [Bg; Kc Bg] g
    AK = np.vstack([d.Ad, Kc @ d.Ad])
    BK = np.vstack([Bg, Kc @ Bg])
    BK1 = np.vstack([d.B1[:, cols], Kc @ d.B1[:, cols]])
    Nf = tf.size
    rows = [law.terms_at_step(h) for law in real.laws]
    done = None
    if feedback_compiled.available(Nf) and all(r is not None for r in rows):
        done = feedback_compiled.run_feedback(AK, BK, BK1, d.B0, d.B1, Kc, U, kin_u, np.array(rows), x_init, nsub,
                                              t.size)
    if done is not None:
        X, G, x = done
    else:
        X, G, x = _feedback_loop(real, d, U, kin_u, AK, BK, BK1, x_init, nsub, t.size, h)
    Ucoarse = U[::nsub].copy()
    Ucoarse[:, cols] = G[::nsub]
    dUc = dU[::nsub]  # the slope of the sub-step ending at each sample (left limit, as FOH outputs)
    y = X @ ss.C.T + Ucoarse @ ss.D.T + dUc @ ss.E.T
    return SimulationResult(t, y, ss.output_names, x.copy())


def _feedback_loop(real: EffectRealisation, d: DiscreteFOH, U: np.ndarray, kin_u: np.ndarray, AK: np.ndarray,
                   BK: np.ndarray, BK1: np.ndarray, x_init: np.ndarray, nsub: int, n_out: int, h: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sub-step loop in Python, for any element law (the compiled kernel takes the library's form)."""
    Kc = real.Kc
    L = len(real.laws)
    n = real.ss.n_states
    laws = [law.at_step(h) for law in real.laws]
    Nf = U.shape[0]
    G = np.zeros((Nf, L))
    X = np.empty((n_out, n))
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
    return X, G, x


class EffectStepper:
    """Sample-by-sample integration of a model with effects, for the live node (any, irregular ``dt``).

    Same interface as :class:`~moto_vib_ros.dynamics.simulate.StreamingSimulator`: ``reset(t0, u0)``,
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
        self._g_fresh = False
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
        for i, src in enumerate(self.real.sources):
            U[nd + i] = float(src.node_force(t))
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
        self._g_fresh = True  # the first step sets it again with its own sub-step's law, as offline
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
            raise MotoVibError(f"t: expected a time after {self._t!r} s, got {t!r}")
        u = np.asarray(u, float).reshape(self.real.n_drive)
        nsub = self.real.substeps(dt, self.max_step_s)
        h = dt / nsub
        d = self._discrete.get(h)
        laws = [law.at_step(h) for law in self.real.laws]  # once a sample: every sub-step has length h
        if self._g_fresh:  # a start from a state in motion (a regime's): its tension at this step's law
            self._g, self._g_fresh = self._tensions(self._x, self._U, np.zeros_like(self._U), laws), False
        u_prev = self._U[: self.real.n_drive].copy()
        x, Ua = self._x, self._U
        for j in range(1, nsub + 1):
            Ub = self._full(self._t + j * h, u_prev + (u - u_prev) * (j / nsub))
            dU = (Ub - Ua) / h
            x = self._substep(x, Ua, Ub, dU, h, d, laws)
            Ua = Ub
        self._x, self._U, self._t = x, Ua, float(t)
        return self._outputs(x, Ua, dU)
