"""Time-domain engines over one :class:`~moto_vib_ros.dynamics.statespace.StateSpace`.

* :class:`StreamingSimulator` - one sample in, outputs out; any and irregular ``dt`` (the exact
  first-order-hold step matrix of a ``dt`` that recurs is computed once and cached; jittered stamps
  advance mode by mode).
* :func:`simulate` - whole recordings at a uniform rate. The FOH recursion is diagonalised
  (``Ad = V diag(exp(lambda dt)) V^-1``) so that each mode is a first-order IIR filter run by
  ``scipy.signal.lfilter`` in compiled code; it is the same recursion as ``scipy.signal.lsim``
  (interp=True), not an approximation of it. Long recordings (``engine='auto'``, numba installed) run
  the same recursion compiled, on two threads (:mod:`~moto_vib_ros.dynamics.compiled`).
"""

# Over 400 lines: the streaming and the batch engines share the exact FOH step and its caches.
from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
from scipy import signal

from moto_vib_ros.dynamics import compiled, streaming_compiled
from moto_vib_ros.dynamics.statespace import (
    DiscreteFOH,
    ModalForm,
    ModalStepper,
    StateSpace,
    conjugate_pairs,
    discretize_foh,
    discretize_foh_by,
    foh_mode_weights_block,
    linear_recurrence,
)
from moto_vib_ros.errors import MotoVibError, UnknownNameError


@dataclass(frozen=True)
class SimulationResult:
    """Outputs ``y`` (N, p) at times ``t`` (N,) [s], columns named by ``output_names``."""

    t: np.ndarray
    y: np.ndarray
    output_names: tuple[str, ...]
    final_state: np.ndarray

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.y[:, self.output_names.index(name)]
        except ValueError:
            raise UnknownNameError(f"unknown output {name!r}; outputs are {', '.join(self.output_names)}") from None


def _initial_state(ss: StateSpace, u0: np.ndarray, x0: str | np.ndarray | None) -> np.ndarray:
    if x0 is None or (isinstance(x0, str) and x0 == "rest"):
        return ss.rest_state(u0)
    if isinstance(x0, str) and x0 == "zero":
        return np.zeros(ss.n_states)
    x = np.asarray(x0, dtype=float)
    if x.shape != (ss.n_states,):
        raise MotoVibError(f"x0: expected 'rest', 'zero' or an array of {ss.n_states} states, got shape {x.shape}")
    return x.copy()


def uniform_step(t: np.ndarray, float_resolution: bool = False, rel_tol: float = 1e-9) -> float | None:
    """The step of a uniform grid ``t`` [s], None when it is not: uniform to ``rel_tol`` of a step, or with
    ``float_resolution`` also to the float resolution of its values (a grid built at epoch stamps, ~1.7e9 s,
    cannot be finer than 2.4e-7 s; recorded stamps that wiggle that much are integrated step by step)."""
    if t.size < 2:
        return None
    dt = float((t[-1] - t[0]) / (t.size - 1))
    tol = rel_tol * max(dt, 1e-300) + 1e-12
    if float_resolution:
        tol += 2 * float(np.spacing(max(abs(t[0]), abs(t[-1]))))
    return dt if float(np.max(np.abs(np.diff(t) - dt))) <= tol else None


def finer_grid(t: np.ndarray, substeps: int) -> np.ndarray:
    """The uniform grid ``t`` at ``substeps`` times its rate, every ``substeps``-th point one of ``t``'s (its
    step taken from the whole span: a float grid far from 0 does not step by exactly its nominal step)."""
    if substeps == 1 or t.size < 2:
        return t
    return t[0] + np.arange((t.size - 1) * substeps + 1) * ((t[-1] - t[0]) / ((t.size - 1) * substeps))


def check_inputs(t: np.ndarray, u: np.ndarray, n_inputs: int, input_names: Sequence[str] = ()
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``t`` (N,) and ``u`` (N, n_inputs) as float arrays, or a ValueError saying what is wrong with them:
    N >= 2 samples, finite values, strictly increasing times (the one input check of every engine)."""
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    if u.ndim == 1:
        u = u[:, None]
    if t.ndim != 1 or t.size < 2:
        raise MotoVibError(f"t: expected a 1-D array of at least 2 sample times [s], got shape {t.shape}")
    if u.shape != (t.size, n_inputs):
        names = f" for inputs {tuple(input_names)}" if input_names else ""
        raise MotoVibError(f"u: expected shape ({t.size}, {n_inputs}){names}, got {u.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(u))):
        raise MotoVibError("t, u: expected finite values (found NaN or Inf)")
    if np.any(np.diff(t) <= 0):
        raise MotoVibError("t: expected strictly increasing sample times")
    return t, u


DISCRETISED_CACHE = 64  # distinct (A, B, dt) remembered: a fit integrates the same few bodies hundreds of times
_discretised: OrderedDict[bytes, tuple[DiscreteFOH, ModalForm | None, np.ndarray | None]] = OrderedDict()
_discretised_lock = threading.Lock()


def _read_only(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.setflags(write=False)


def discretised(ss: StateSpace, dt: float) -> tuple[DiscreteFOH, ModalForm | None, np.ndarray | None]:
    """``(FOH step, modal form, exp(lam dt))`` of ``ss`` at step ``dt`` [s], the same values computed once
    per distinct ``(A, B, dt)`` (its arrays read-only): the matrix exponential and the eigendecomposition
    cost more than integrating a short span. The modal form is None for a (nearly) defective ``A``."""
    A, B = np.ascontiguousarray(ss.A, float), np.ascontiguousarray(ss.B, float)
    key = hashlib.blake2b(np.array([*A.shape, *B.shape, dt]).tobytes() + A.tobytes() + B.tobytes(),
                          digest_size=20).digest()
    with _discretised_lock:
        hit = _discretised.get(key)
        if hit is not None:
            _discretised.move_to_end(key)
            return hit
    d = discretize_foh(ss, dt)
    modal = ModalForm.of(ss)  # the stepper's eigendecomposition: Ad = V diag(exp(lam dt)) V^-1
    lam = None if modal is None else np.exp(modal.lam * dt)
    _read_only(d.Ad, d.B0, d.B1)
    if modal is not None and lam is not None:
        _read_only(modal.lam, modal.V, modal.Vinv_B, modal.Vinv, lam)
    value = (d, modal, lam)
    with _discretised_lock:
        _discretised[key] = value
        while len(_discretised) > DISCRETISED_CACHE:
            _discretised.popitem(last=False)
    return value


def simulate(
    ss: StateSpace,
    t: np.ndarray,
    u: np.ndarray,
    outputs: Sequence[str] | None = None,
    x0: str | np.ndarray | None = "rest",
    engine: str = "auto",
    uniform_grid: bool = False,
) -> SimulationResult:
    """Simulate a whole recording (inputs linear between samples).

    Parameters
    ----------
    ss : StateSpace
    t : array (N,)
        Sample times [s]; uniform spacing uses the modal engine, irregular spacing the stepper.
    u : array (N, m) or (N,)
        Inputs at the sample times (road displacement [m], or acceleration [m/s^2]).
    outputs : names, optional
        Outputs to compute (default all); fewer outputs cost less time and memory.
    x0 : 'rest' (static equilibrium at ``u[0]``), 'zero', or a state vector.
    engine : 'auto', 'lfilter' or 'compiled'
        How a uniform recording's modal recursion runs: per mode pair in ``scipy.signal.lfilter``, or
        compiled by numba (the extra ``[fast]``); 'auto' compiles from
        :data:`~moto_vib_ros.dynamics.compiled.MIN_SAMPLES` samples when numba is installed.
    uniform_grid : bool
        ``t`` was built uniform (e.g. a finer analysis grid at epoch stamps): uniform to its float
        resolution is uniform. Recorded stamps are otherwise taken step by step as they are.
    """
    if engine not in ("auto", "lfilter", "compiled"):
        raise MotoVibError(f"engine: expected 'auto', 'lfilter' or 'compiled', got {engine!r}")
    if engine == "compiled" and not compiled.numba_installed():
        raise MotoVibError("engine 'compiled' needs numba (pip install 'moto_vib_ros[fast]')")
    t, u = check_inputs(t, u, ss.n_inputs, ss.input_names)
    sel = ss.select_outputs(outputs)
    x_init = _initial_state(ss, u[0], x0)
    dt = uniform_step(t, float_resolution=uniform_grid)
    if dt is None:
        return _simulate_stepwise(sel, t, u, x_init)
    d, modal, lam = discretised(ss, dt)
    if modal is None or lam is None:  # (nearly) defective: the modal form would lose accuracy
        return _simulate_direct(sel, d, t, u, x_init)
    if engine == "compiled" or (engine == "auto" and compiled.available(t.size)):
        out = compiled.run_modal(lam, modal.V, modal.Vinv, d.B0, d.B1, sel.C, sel.D, sel.E,
                                 dt, u, x_init, strict=engine == "compiled")
        if out is not None:
            return SimulationResult(t, out[0], sel.output_names, out[1])
    return _simulate_modal(sel, d, t, u, x_init, lam=lam, V=modal.V)


def _mode_groups(lam: np.ndarray) -> list[tuple[int, ...]]:
    """Pairs of modes sharing one real second-order filter: conjugate pairs, then real poles two by two."""
    groups: list[tuple[int, ...]] = list(conjugate_pairs(lam))
    real = [int(i) for i in np.flatnonzero(lam.imag == 0)]
    groups += [tuple(real[i : i + 2]) for i in range(0, len(real), 2)]
    return groups


def _simulate_modal(ss: StateSpace, d: DiscreteFOH, t: np.ndarray, u: np.ndarray, x_init: np.ndarray, *,
                    lam: np.ndarray, V: np.ndarray) -> SimulationResult:
    """Real parallel form of the diagonalised FOH recursion.

    Mode ``i`` obeys ``q_i[k] = lam_i q_i[k-1] + P0_i u[k-1] + P1_i u[k]``. Two modes (a conjugate
    pair, or two real poles) share the real filter ``1 / ((1 - lam_1 z^-1)(1 - lam_2 z^-1))``; the
    output ``C V q`` of the pair is that filter applied to the inputs followed by a 3-tap real FIR,
    so every recursion runs in compiled code on real data. The initial state adds a decaying
    ``lam^k`` transient, computed only while it is above round-off.
    """
    Vinv = np.linalg.inv(V)
    N, m = u.shape
    uT = np.ascontiguousarray(u.T)  # (m, N): rows are contiguous for lfilter and matmul
    yT = ss.D @ uT
    if np.any(ss.E):
        yT[:, 1:] += ss.E @ (np.diff(uT, axis=1) / d.dt)  # no slope at the recording's first sample
    CV = ss.C @ V
    P0, P1 = Vinv @ d.B0, Vinv @ d.B1
    a0 = Vinv @ x_init - P1 @ u[0]  # q = q_tilde + a0 lam^k; the filters below start at rest
    groups = _mode_groups(lam)
    ng = len(groups)
    dens, zis = [], []
    taps = np.zeros((3, lam.size, ng * m), dtype=complex)  # q_tilde_i[k] = sum_l taps[l, i] @ R[k - l]
    for g, group in enumerate(groups):
        poles = lam[list(group)]
        dens.append(np.real(np.poly(poles)))
        zis.append(np.zeros((m, len(group))))
        cols = slice(g * m, (g + 1) * m)
        for gi, i in enumerate(group):
            other = lam[group[1 - gi]] if len(group) == 2 else 0.0
            taps[0, i, cols], taps[1, i, cols], taps[2, i, cols] = P1[i], P0[i] - other * P1[i], -other * P0[i]
        span = _transient_length(float(np.max(np.abs(poles))), N)
        powk = poles[None, :] ** np.arange(span)[:, None]  # (span, g)
        yT[:, :span] += np.real(CV[:, list(group)] @ (powk * a0[list(group)]).T)
    G = [np.real(CV @ taps[lag]) for lag in range(3)]  # (p, ng*m) each
    # Chunks bound the memory of the filtered inputs R (ng*m rows); two columns of history carry lags.
    chunk = 1 << 14
    R = np.zeros((ng * m, chunk + 2))
    L = 0
    for start in range(0, N, chunk):
        R[:, :2] = R[:, L : L + 2]  # the previous chunk's last two filtered samples (zeros at start)
        L = min(chunk, N - start)
        for g in range(ng):
            R[g * m : (g + 1) * m, 2 : L + 2], zis[g] = signal.lfilter(
                [1.0], dens[g], uT[:, start : start + L], axis=1, zi=zis[g]
            )
        block = yT[:, start : start + L]
        block += G[0] @ R[:, 2 : L + 2]
        block += G[1] @ R[:, 1 : L + 1]
        block += G[2] @ R[:, : L]
    last = [R[:, L + 1 - lag] for lag in range(3)]
    q_last = sum(taps[lag] @ last[lag] for lag in range(3)) + a0 * lam ** (N - 1)
    x_final = np.real(V @ q_last)
    return SimulationResult(t, yT.T, ss.output_names, x_final)


def _transient_length(r: float, n: int) -> int:
    """Samples until ``r^k`` (``r = |lam|``) falls below 1e-18 (capped at ``n``)."""
    if r >= 1.0:
        return n
    if r == 0.0:
        return 1
    return min(n, int(np.ceil(np.log(1e-18) / np.log(r))) + 1)


def _simulate_direct(ss: StateSpace, d: DiscreteFOH, t: np.ndarray, u: np.ndarray, x_init: np.ndarray
                     ) -> SimulationResult:
    x = np.empty((t.size, ss.n_states))
    x[0] = x_init
    for k in range(1, t.size):
        x[k] = d.Ad @ x[k - 1] + d.B0 @ u[k - 1] + d.B1 @ u[k]
    du = np.vstack([np.zeros((1, u.shape[1])), np.diff(u, axis=0)]) / d.dt
    y = x @ ss.C.T + u @ ss.D.T + du @ ss.E.T
    return SimulationResult(t, y, ss.output_names, x[-1].copy())


def _simulate_stepwise(ss: StateSpace, t: np.ndarray, u: np.ndarray, x_init: np.ndarray) -> SimulationResult:
    stepper = StreamingSimulator(ss)
    y = np.empty((t.size, ss.C.shape[0]))
    y[0] = stepper.reset(t[0], u[0], x_init)
    for k in range(1, t.size):
        y[k] = stepper.step(t[k], u[k])
    return SimulationResult(t, y, ss.output_names, stepper.state.copy())


Entry = TypeVar("Entry")


class StepLengthCache(Generic[Entry]):
    """Discretisations per step length (quantised to ``resolution`` s) for the streaming steppers.

    An entry is built only for a length that recurs while few distinct lengths are about (uniform or
    lattice-stamped streams); wall-clock jitter makes hundreds, each met about once, and building for
    them would thrash: :meth:`get` then returns None and the caller steps mode by mode. With
    ``always_build`` (no modal form to fall back on) every length is built.
    """

    def __init__(self, build: Callable[[float], Entry], size: int = 256, resolution: float = 1e-9,
                 always_build: bool = False) -> None:
        self._build = build
        self.size = int(size)
        self.resolution = float(resolution)
        self.always_build = always_build
        self._entries: OrderedDict[int, Entry] = OrderedDict()
        self._seen: OrderedDict[int, int] = OrderedDict()  # recent lengths -> call index last met
        self._calls = 0

    def __len__(self) -> int:
        return len(self._entries)

    def get(self, dt: float) -> Entry | None:
        key = round(dt / self.resolution)
        entry = self._entries.get(key)
        if entry is not None:
            self._entries.move_to_end(key)
            return entry
        if not self.always_build:
            self._calls += 1
            seen = self._seen
            recurring = key in seen
            seen[key] = self._calls
            seen.move_to_end(key)
            while next(iter(seen.values())) < self._calls - 4 * self.size:
                seen.popitem(last=False)  # forget lengths not met in the last few cache sizes of steps
            if not recurring or len(seen) > self.size:
                return None
        entry = self._build(dt)  # the first step of this length sets it; later ones within resolution share it
        self._entries[key] = entry
        if len(self._entries) > self.size:
            self._entries.popitem(last=False)
        return entry


@dataclass(frozen=True)
class _BlockModes:
    """The modes :meth:`StreamingSimulator.step_block` carries: one of each conjugate pair (its twin's
    share is the conjugate, so ``V`` and ``C V`` take it twice) and every real mode."""

    lam: np.ndarray
    Vinv_B: np.ndarray
    Vinv: np.ndarray
    V: np.ndarray  # columns of the kept modes, x2 for a pair
    CV: np.ndarray

    @classmethod
    def of(cls, modal: ModalForm, C: np.ndarray) -> _BlockModes:
        pairs = conjugate_pairs(modal.lam)
        twins = {j for _, j in pairs}
        upper = {i for i, _ in pairs}
        keep = [i for i in range(modal.lam.size) if i not in twins]
        weight = np.array([2.0 if i in upper else 1.0 for i in keep])
        V = modal.V[:, keep] * weight
        return cls(modal.lam[keep], modal.Vinv_B[keep], modal.Vinv[keep], V, C @ V)


class StreamingSimulator:
    """Sample-by-sample integration for a live node: ``step(t, u)`` returns the outputs at ``t``.

    One fused matrix product per sample: ``[x[k+1]; y[k+1]] = W(dt) [x[k]; u[k]; u[k+1]]``. ``W`` is
    cached per distinct ``dt`` (quantised to ``dt_resolution`` seconds) once that step length recurs
    while few distinct lengths are about. Otherwise the modes advance one by one
    (:class:`~moto_vib_ros.dynamics.statespace.ModalStepper`, the same recursion): wall-clock stamps jitter
    by microseconds, so nearly every ``dt`` is new and building ``W`` for it would never pay.

    Parameters
    ----------
    ss : StateSpace
    outputs : names, optional
        Outputs returned by :meth:`step` (default all of ``ss``).
    cache_size : int
        Distinct step lengths kept.
    dt_resolution : float
        Step lengths closer than this [s] share one discretisation.
    compiled : bool, optional
        Step uncached lengths and blocks with the compiled loop
        (:mod:`~moto_vib_ros.dynamics.streaming_compiled`; default: when numba is installed), else in numpy.
        The same recursion either way; loading it costs about a second once per process.
    """

    def __init__(self, ss: StateSpace, outputs: Sequence[str] | None = None, cache_size: int = 256,
                 dt_resolution: float = 1e-9, compiled: bool | None = None) -> None:
        self.ss = ss.select_outputs(outputs)
        self.output_names = self.ss.output_names
        self._n = ss.n_states
        self._m = ss.n_inputs
        self._half_res = 0.5 * float(dt_resolution)
        self._buf = np.zeros(self._n + 2 * self._m)
        n, m = self._n, self._m
        self._x, self._u_prev, self._u_new = self._buf[:n], self._buf[n : n + m], self._buf[n + m :]
        self._out = np.zeros(n + self.ss.C.shape[0])
        self._out_x, self._out_y = self._out[:n], self._out[n:]
        self._last_dt = float("nan")
        self._last_W = np.zeros((0, 0))
        self._t: float | None = None
        modal = ModalForm.of(self.ss)
        self._modal_stepper = None if modal is None else ModalStepper(modal, self.ss.C)
        self._E_zero = not np.any(self.ss.E)
        self._cache = StepLengthCache(self._step_matrix, cache_size, dt_resolution, always_build=modal is None)
        self._modal = modal
        self._block = None if modal is None else _BlockModes.of(modal, self.ss.C)
        self._kernel = None
        if self._block is not None and compiled is not False:
            self._kernel = streaming_compiled.load()
            if compiled and self._kernel is None:
                raise RuntimeError("compiled=True: the compiled step loop needs numba (extra [fast]) and a "
                                   "writable kernel cache (MOTO_VIB_KERNEL_CACHE)")
        if self._kernel is not None:
            b = self._block
            self._kargs = streaming_compiled.pack(b.lam, b.Vinv, b.Vinv_B, b.V, b.CV, self.ss.D, self.ss.E)
            self._one_u = np.empty((1, self._m))
            self._one_dt = np.empty(1)

    @property
    def state(self) -> np.ndarray:
        return self._buf[: self._n]

    @property
    def compiled(self) -> bool:
        """Whether uncached step lengths and blocks run in the compiled loop."""
        return self._kernel is not None

    @property
    def time(self) -> float | None:
        return self._t

    def reset(self, t0: float, u0: Sequence[float] | np.ndarray, x0: str | np.ndarray | None = "rest") -> np.ndarray:
        """Start at time ``t0`` [s] with input ``u0``; returns the outputs there."""
        u0 = np.asarray(u0, dtype=float).reshape(self._m)
        x = _initial_state(self.ss, u0, x0)
        n, m = self._n, self._m
        self._buf[:n] = x
        self._buf[n + m :] = u0
        self._t = float(t0)
        return self.ss.C @ x + self.ss.D @ u0

    def _step_matrix(self, h: float) -> np.ndarray:
        """``W(h)``, from the closed form per mode (~20 us) rather than a matrix exponential (~0.5 ms)."""
        d = discretize_foh_by(self.ss, h, self._modal)
        C, D, E = self.ss.C, self.ss.D, self.ss.E
        return np.vstack([
            np.hstack([d.Ad, d.B0, d.B1]),
            np.hstack([C @ d.Ad, C @ d.B0 - E / h, C @ d.B1 + D + E / h]),
        ])

    def step(self, t: float, u: Sequence[float] | np.ndarray) -> np.ndarray:
        """Advance to time ``t`` [s] (> the previous time) with input ``u``; returns the outputs."""
        if self._t is None:
            return self.reset(t, u)
        dt = t - self._t
        W = self._last_W
        if not abs(dt - self._last_dt) < self._half_res:  # fast path: a uniform stream reuses the last W
            if not dt > 0:
                raise MotoVibError(f"t: expected a time after {self._t!r} s, got {t!r}")
            W = self._cache.get(dt)
        self._t = t
        if W is None and self._kernel is not None:  # a step length without a cached W, compiled
            self._one_u[0] = u
            self._one_dt[0] = dt
            y1 = np.empty((1, self.ss.C.shape[0]))
            self._kernel(*self._kargs, self._buf, self._one_u, self._one_dt, y1)  # moves the inputs along too
            return y1[0]
        self._u_prev[:] = self._u_new
        self._u_new[:] = u
        if W is None:  # a step length without a cached W, in numpy
            assert self._modal_stepper is not None
            x_cx = self._modal_stepper.advance(self._buf, dt)
            n = self._n
            self._x[:] = x_cx[:n]
            y = x_cx[n:] + self.ss.D @ self._u_new
            return y if self._E_zero else y + self.ss.E @ ((self._u_new - self._u_prev) / dt)
        if W is not self._last_W:
            self._last_W, self._last_dt = W, dt
        np.dot(W, self._buf, out=self._out)
        self._x[:] = self._out_x
        return self._out_y.copy()

    def step_block(self, t: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Advance through the increasing stamps ``t`` [s] (all after the current time) with inputs ``u``
        (one row per stamp); the outputs, one row per stamp. The same FOH recursion as :meth:`step`, for
        every sample at once (:func:`~moto_vib_ros.dynamics.statespace.linear_recurrence` over the modes):
        a live node takes every waiting sample and steps them together. Needs a started simulator."""
        t = np.asarray(t, dtype=float)
        u = np.asarray(u, dtype=float).reshape(t.size, self._m)
        if self._t is None:
            raise MotoVibError("step_block: expected a started simulator (reset or step first)")
        dts = np.empty_like(t)
        dts[0] = t[0] - self._t
        np.subtract(t[1:], t[:-1], out=dts[1:])
        if not (dts > 0).all():
            raise MotoVibError(f"t: expected increasing times after {self._t!r} s")
        blk = self._block
        if blk is None or t.size == 1:  # a defective A has no modal recursion: one by one
            return np.array([self.step(tk, uk) for tk, uk in zip(t, u, strict=True)])
        if self._kernel is not None:
            y = np.empty((t.size, self.ss.C.shape[0]))
            self._kernel(*self._kargs, self._buf, np.ascontiguousarray(u), dts, y)
            self._t = float(t[-1])
            return y
        U = np.vstack([self._u_new, u])
        bu = U @ blk.Vinv_B.T  # inputs in modal coordinates, one row per sample
        e, w0, w1 = foh_mode_weights_block(blk.lam, dts)
        xi = linear_recurrence(e, w0 * bu[:-1] + w1 * bu[1:], blk.Vinv @ self._x)
        y = (xi @ blk.CV.T).real + u @ self.ss.D.T
        if not self._E_zero:
            y += (np.diff(U, axis=0) / dts[:, None]) @ self.ss.E.T
        self._x[:] = (blk.V @ xi[-1]).real
        self._u_prev[:] = U[-2]
        self._u_new[:] = U[-1]
        self._t = float(t[-1])
        return y
