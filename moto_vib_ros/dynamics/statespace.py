"""Continuous state-space forms of a model and their exact first-order-hold discretisation.

Two realisations over one :class:`~moto_vib_ros.model.Model`:

* :func:`road_state_space` - the full model driven by road **displacement** (eq. 1-2). The tyre
  damper term ``Bc u'`` is realised without differentiating the road profile by the change of state
  ``w = z' - M^-1 Bc u`` (a standard trick for input-derivative terms), giving 2n states
  ``x = [z, w]``.
* :func:`prescribed_motion_state_space` - some nodes follow a measured **acceleration** (seat IMU
  driving the rider chain; axle IMUs driving the motorcycle from the wheels). The free nodes are
  written relative to the quasi-static motion of the driven ones, ``z_f = y + R z_p`` with
  ``R = -K_ff^-1 K_fp``, so the input is the acceleration itself and nothing is integrated twice
  (drift-free; a constant accelerometer bias only gives a constant static deflection).

Outputs (names ``disp.<node>``, ``vel.<node>``, ``acc.<node>``, ``seat_force``) are
``y = C x + D u + E u'``; ``E`` is non-zero only for the accelerations of road-contacting nodes, where
the tyre damper force ``c (u' - z')`` makes the road velocity appear directly. Under first-order hold
``u'`` is the slope of the current sample interval, so those outputs are the exact left limits.
"""

# Over 400 lines: the three realisations share one assembly of the netlist's matrices.
from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import linalg

from moto_vib_ros.errors import MotoVibError, UnknownNameError
from moto_vib_ros.model import Element, Model, assemble


@dataclass(frozen=True)
class StateSpace:
    """``x' = A x + B u``, ``y = C x + D u + E u'`` with named states, inputs and outputs (SI units)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    E: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    def output_index(self, names: Sequence[str] | None) -> np.ndarray:
        if names is None:
            return np.arange(len(self.output_names))
        idx = []
        for n in names:
            if n not in self.output_names:
                raise UnknownNameError(f"unknown output {n!r}; outputs are {', '.join(self.output_names)}")
            idx.append(self.output_names.index(n))
        return np.array(idx, dtype=int)

    def select_outputs(self, names: Sequence[str] | None) -> StateSpace:
        """The same system with only the named outputs (in the order given)."""
        idx = self.output_index(names)
        return StateSpace(
            self.A, self.B, self.C[idx], self.D[idx], self.E[idx],
            self.state_names, self.input_names, tuple(self.output_names[i] for i in idx),
        )

    def rest_state(self, u0: np.ndarray) -> np.ndarray:
        """Static equilibrium for a constant input ``u0``: ``A x + B u0 = 0``."""
        return -np.linalg.solve(self.A, self.B @ np.asarray(u0, dtype=float))

    def frequency_response(self, freq_hz: np.ndarray) -> np.ndarray:
        """Complex output/input response ``(N, p, m)``: ``C (jwI - A)^-1 B + D + jw E``."""
        s = 1j * 2 * np.pi * np.asarray(freq_hz, dtype=float)
        eye = np.eye(self.n_states)
        X = np.linalg.solve(s[:, None, None] * eye - self.A, np.broadcast_to(self.B, (s.size, *self.B.shape)))
        return self.C @ X + self.D + s[:, None, None] * self.E


NodeForce = tuple[str, np.ndarray]  # (input label, force per unit input on each node [N])


def road_state_space(model: Model, node_forces: Sequence[NodeForce] = ()) -> StateSpace:
    """The full model driven by road displacement ``u`` [m] (one column per model input).

    ``node_forces`` appends force inputs ``force.<label>`` [N]: each a vector over the nodes saying
    how one unit of that input pushes each node (an element's pair of equal and opposite forces, or
    one node's exogenous force). They enter ``M z''`` directly, so no ``E`` term.
    """
    mats = assemble(model)
    n, m = mats.Bk.shape
    Minv = np.diag(1.0 / np.diag(mats.M))
    MinvBc = Minv @ mats.Bc
    F = np.column_stack([np.asarray(v, float) for _, v in node_forces]) if node_forces else np.zeros((n, 0))
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ mats.K, -Minv @ mats.C]])
    B = np.vstack([MinvBc, Minv @ (mats.Bk - mats.C @ MinvBc)])  # from w = z' - M^-1 Bc u
    nf = F.shape[1]
    MinvBc = np.hstack([MinvBc, np.zeros((n, nf))])  # force inputs do not enter the velocity change of state
    B = np.hstack([B, np.vstack([np.zeros((n, nf)), Minv @ F])])
    m += nf
    # Outputs: z = [I 0] x ; z' = [0 I] x + M^-1 Bc u ; z'' = A_lower x + B_lower u + M^-1 Bc u'
    C_pos = np.hstack([np.eye(n), np.zeros((n, n))])
    C_vel = np.hstack([np.zeros((n, n)), np.eye(n)])
    C_acc = A[n:]
    rider_idx = [model.node_index(r) for r in model.rider]
    mass_row = np.zeros(n)
    mass_row[rider_idx] = model.masses[rider_idx]
    force_C, force_D = mass_row @ C_acc, mass_row @ B[n:]
    for el, r, o in across_seat_elements(model):  # the pad carries the rider's inertia less what these do
        i, j = model.node_index(r), model.node_index(o)
        force_C = force_C + el.stiffness * (C_pos[i] - C_pos[j]) + el.damping * (C_vel[i] - C_vel[j])
        force_D = force_D + el.damping * (MinvBc[i] - MinvBc[j])
    C = np.vstack([C_pos, C_vel, C_acc, force_C])
    D = np.vstack([np.zeros((n, m)), MinvBc, B[n:], force_D])
    E = np.vstack([np.zeros((2 * n, m)), MinvBc, mass_row @ MinvBc])
    nodes = model.node_names
    outputs = [f"disp.{x}" for x in nodes] + [f"vel.{x}" for x in nodes] + [f"acc.{x}" for x in nodes]
    outputs.append("seat_force")
    states = [f"z.{x}" for x in nodes] + [f"w.{x}" for x in nodes]
    inputs = model.input_names + tuple(f"force.{label}" for label, _ in node_forces)
    return StateSpace(A, B, C, D, E, tuple(states), inputs, tuple(outputs))


def free_nodes_for(model: Model, driven: Sequence[str]) -> tuple[str, ...]:
    """Nodes whose motion the driven nodes fully determine: those not reaching a road input
    except through a driven node (e.g. the rider chain when the seat is driven)."""
    driven_set = set(driven)
    for d in driven:
        model.node_index(d)
    adjacency: dict[str, set[str]] = {x: set() for x in model.node_names}
    touches_road: set[str] = set()
    for e in model.elements:
        if e.b in adjacency:
            adjacency[e.a].add(e.b)
            adjacency[e.b].add(e.a)
        else:
            touches_road.add(e.a)
    free: list[str] = []
    seen: set[str] = set(driven_set)
    for start in model.node_names:
        if start in seen:
            continue
        component, stack, grounded, attached = [], [start], False, False
        seen.add(start)
        while stack:
            node = stack.pop()
            component.append(node)
            grounded |= node in touches_road
            for nb in adjacency[node]:
                if nb in driven_set:
                    attached = True
                elif nb not in seen:
                    seen.add(nb)
                    stack.append(nb)
        if attached and not grounded:
            free.extend(component)
    return tuple(x for x in model.node_names if x in free)


# one derivation (the free nodes' equations with the driven ones' motion as inputs): long, kept whole
def prescribed_motion_state_space(model: Model, driven: Sequence[str], velocity_leak_hz: float = 0.02,
                                  node_forces: Sequence[NodeForce] = ()) -> StateSpace:
    """Free nodes driven by the measured dynamic accelerations [m/s^2] of the ``driven`` nodes.

    With ``z_f = y + R z_p``, ``R = -K_ff^-1 K_fp``:
    ``M_ff y'' + C_ff y' + K_ff y = -M_ff R a_p - G v_p`` with ``G = C_ff R + C_fp``.
    ``G`` vanishes when each free group hangs from one driven node (rider chain on the seat; the
    paper's layout driven from both axles), so no velocity is needed and the realisation is exact.
    Otherwise ``v_p`` comes from a leaky integrator ``v' = a - 2 pi f_leak v`` (drift-free; its
    error is confined below ``velocity_leak_hz``) - except when elements join the rider to driven nodes
    after the first (:func:`across_seat_elements`: the seat, then a backrest's chassis): then the inputs
    also hold each later node's velocity ``relvel.<node>`` [m/s] and displacement ``reldisp.<node>`` [m]
    relative to the first, and the realisation is exact (``G 1 = 0``, so ``G v_p = sum_j G_j d_j'``; the
    seat force, eq. 14 less what those elements carry, needs their elongation ``y_r + sum_j R_rj d_j - d_o``).
    The absolute acceleration of a free node is ``y'' + R a_p = M_ff^-1 (-K_ff y - C_ff y' - G v_p)``;
    ``rel_disp``/``rel_vel`` are a node's motion relative to the first driven node (``y`` when it is the only
    one), which element laws on this realisation are integrated on.
    ``node_forces`` (as in :func:`road_state_space`) add ``M_ff^-1 f_f`` to both; a force on a driven node
    changes nothing.
    """
    driven = tuple(driven)
    free = free_nodes_for(model, driven)
    if not free:
        raise MotoVibError(f"driving {driven} leaves no node whose motion it determines")
    mats = assemble(model)
    fi = [model.node_index(x) for x in free]
    pi = [model.node_index(x) for x in driven]
    Mff, Cff, Kff = (mats.M[np.ix_(fi, fi)], mats.C[np.ix_(fi, fi)], mats.K[np.ix_(fi, fi)])
    Cfp, Kfp = mats.C[np.ix_(fi, pi)], mats.K[np.ix_(fi, pi)]
    R = -np.linalg.solve(Kff, Kfp)
    G = Cff @ R + Cfp
    nf, npd = len(fi), len(pi)
    Minv = np.diag(1.0 / np.diag(Mff))
    cross = [(el, r, o) for el, r, o in across_seat_elements(model) if r in free and o in driven[1:]]
    nrel = npd - 1 if cross else 0  # relvel and reldisp inputs of the driven nodes after the first
    use_velocity = not cross and not np.allclose(G, 0.0, atol=1e-9 * max(1.0, np.abs(Cff).max()))
    nv = npd if use_velocity else 0
    ns = 2 * nf + nv
    nin = npd + 2 * nrel
    Ff = (np.column_stack([np.asarray(v, float)[fi] for _, v in node_forces]) if node_forces
          else np.zeros((nf, 0)))
    nfo = Ff.shape[1]
    A = np.zeros((ns, ns))
    B = np.zeros((ns, nin + nfo))
    A[:nf, nf : 2 * nf] = np.eye(nf)
    A[nf : 2 * nf, :nf] = -Minv @ Kff
    A[nf : 2 * nf, nf : 2 * nf] = -Minv @ Cff
    B[nf : 2 * nf, :npd] = -R  # -M^-1 M R a_p
    B[nf : 2 * nf, nin:] = Minv @ Ff
    acc_free = np.zeros((nf, ns))
    acc_free[:, :nf] = -Minv @ Kff
    acc_free[:, nf : 2 * nf] = -Minv @ Cff
    acc_free_D = np.zeros((nf, nin + nfo))
    acc_free_D[:, nin:] = Minv @ Ff
    if use_velocity:
        A[nf : 2 * nf, 2 * nf :] = -Minv @ G
        A[2 * nf :, 2 * nf :] = -2 * np.pi * velocity_leak_hz * np.eye(npd)
        B[2 * nf :, :npd] = np.eye(npd)
        acc_free[:, 2 * nf :] = -Minv @ G
    if nrel:
        vel_cols = slice(npd, npd + nrel)
        B[nf : 2 * nf, vel_cols] = -Minv @ G[:, 1:]
        acc_free_D[:, vel_cols] = -Minv @ G[:, 1:]
    # Output rows: disp/vel of free nodes relative to the first driven node (y, plus R's share of the later
    # driven nodes' relative motion), absolute acc of free and driven nodes, seat force.
    C_rows = [np.hstack([np.eye(nf), np.zeros((nf, ns - nf))]), A[:nf], acc_free, np.zeros((npd, ns))]
    drive_D = np.zeros((npd, nin + nfo))
    drive_D[:, :npd] = np.eye(npd)
    rel_disp_D, rel_vel_D = np.zeros((nf, nin + nfo)), np.zeros((nf, nin + nfo))
    if nrel:
        rel_vel_D[:, npd : npd + nrel] = R[:, 1:]
        rel_disp_D[:, npd + nrel : npd + 2 * nrel] = R[:, 1:]
    D_rows = [rel_disp_D, rel_vel_D, acc_free_D, drive_D]
    names = [f"rel_disp.{x}" for x in free] + [f"rel_vel.{x}" for x in free]
    names += [f"acc.{x}" for x in free] + [f"acc.{x}" for x in driven]
    if nrel:  # the later driven nodes' own relative motion (the inputs), for element kinematics
        later = np.zeros((2 * nrel, nin + nfo))
        later[:nrel, npd + nrel : npd + 2 * nrel] = np.eye(nrel)
        later[nrel:, npd : npd + nrel] = np.eye(nrel)
        C_rows.append(np.zeros((2 * nrel, ns)))
        D_rows.append(later)
        names += [f"rel_disp.{x}" for x in driven[1:]] + [f"rel_vel.{x}" for x in driven[1:]]
    order = list(free) + list(driven)
    acc_C = np.vstack([acc_free, np.zeros((npd, ns))])
    acc_D = np.vstack(D_rows[2:4])
    mass_row = np.array([model.masses[model.node_index(x)] if x in model.rider else 0.0 for x in order])
    if np.any(mass_row):
        force_C, force_D = mass_row @ acc_C, mass_row @ acc_D
        rows_C, rows_D = np.vstack(C_rows), np.vstack(D_rows)
        for el, r, o in cross:  # + k e + c e' of each, e = z_r - z_o from the relative rows above
            for q, coef in (("rel_disp", el.stiffness), ("rel_vel", el.damping)):
                i, j = names.index(f"{q}.{r}"), names.index(f"{q}.{o}")
                force_C = force_C + coef * (rows_C[i] - rows_C[j])
                force_D = force_D + coef * (rows_D[i] - rows_D[j])
        C_rows.append(force_C)
        D_rows.append(force_D)
        names.append("seat_force")
    C = np.vstack([np.atleast_2d(r) for r in C_rows])
    D = np.vstack([np.atleast_2d(r) for r in D_rows])
    states = [f"y.{x}" for x in free] + [f"ydot.{x}" for x in free] + [f"v.{x}" for x in driven][:nv]
    rel = [f"relvel.{x}" for x in driven[1:]][:nrel] + [f"reldisp.{x}" for x in driven[1:]][:nrel]
    inputs = (tuple(f"acc.{x}" for x in driven) + tuple(rel)
              + tuple(f"force.{label}" for label, _ in node_forces))
    return StateSpace(A, B, C, D, np.zeros_like(D), tuple(states), inputs, tuple(names))


MODES = ("road", "imu_seat", "imu_axles")


def across_seat_elements(model: Model) -> list[tuple[Element, str, str]]:
    """``(element, rider end, motorcycle end)`` of each element joining a rider segment to the motorcycle other
    than through the seat (the rider's arms on the handlebar, a backrest on the chassis)."""
    rider = set(model.rider)
    return [(e, a, b) for e in model.elements for a, b in ((e.a, e.b), (e.b, e.a))
            if a in rider and b not in rider and b != model.seat and b in model.node_names]


def across_seat_ends(model: Model) -> tuple[str, ...]:
    """The motorcycle ends of :func:`across_seat_elements`: with the seat, their motion drives the rider chain."""
    ends = {o for _, _, o in across_seat_elements(model)}
    return tuple(n for n in model.node_names if n in ends)


def driving_nodes(model: Model, mode: str) -> tuple[str, ...]:
    """The nodes whose acceleration drives ``mode`` (none for ``road``; for ``imu_seat`` the seat, then
    :func:`across_seat_ends`)."""
    if mode == "road":
        return ()
    if mode == "imu_seat":
        return (model.seat, *across_seat_ends(model))
    if mode == "imu_axles":
        wheels = tuple(i.wheel for i in model.inputs if i.wheel)
        if len(wheels) != 2:
            raise MotoVibError("imu_axles mode: the model's inputs must name their front and rear wheels")
        return wheels
    raise MotoVibError(f"mode: got {mode!r}, expected one of {MODES}")


def rider_chain(model: Model) -> tuple[str, ...]:
    """The nodes the ``imu_seat`` realisation integrates: the rider segments its driving nodes determine."""
    return free_nodes_for(model, driving_nodes(model, "imu_seat"))


STATE_SPACE_CACHE = 64  # distinct (netlist, mode, forces) remembered: a fit realises the same body again and again
_state_spaces: OrderedDict[Hashable, StateSpace] = OrderedDict()
_state_spaces_lock = threading.Lock()


def mode_state_space(model: Model, mode: str, node_forces: Sequence[NodeForce] = ()) -> StateSpace:
    """The one place a mode chooses its state space: ``road`` - the full model driven by the road
    displacements; ``imu_seat`` - the rider chain driven by the seat acceleration; ``imu_axles`` - the
    motorcycle driven by the axle accelerations (front, rear).

    Each distinct netlist, mode and set of node forces is assembled once (its arrays read-only)."""
    try:
        key: Hashable = (model, mode, tuple((name, np.asarray(v, float).tobytes()) for name, v in node_forces))
        hash(key)
    except TypeError:  # an effect holding an unhashable value: assembled each time
        return _mode_state_space(model, mode, node_forces)
    with _state_spaces_lock:
        hit = _state_spaces.get(key)
        if hit is not None:
            _state_spaces.move_to_end(key)
            return hit
    ss = _mode_state_space(model, mode, node_forces)
    for a in (ss.A, ss.B, ss.C, ss.D, ss.E):
        a.setflags(write=False)
    with _state_spaces_lock:
        _state_spaces[key] = ss
        while len(_state_spaces) > STATE_SPACE_CACHE:
            _state_spaces.popitem(last=False)
    return ss


def _mode_state_space(model: Model, mode: str, node_forces: Sequence[NodeForce]) -> StateSpace:
    driven = driving_nodes(model, mode)
    if not driven:
        return road_state_space(model, node_forces)
    return prescribed_motion_state_space(model, driven, node_forces=node_forces)


@dataclass(frozen=True)
class DiscreteFOH:
    """Exact discretisation for inputs linear between samples (first-order hold), step ``dt`` [s].

    ``x[k+1] = Ad x[k] + B0 u[k] + B1 u[k+1]`` (as ``scipy.signal.lsim`` with interpolation) and
    ``y[k+1] = C x[k+1] + D u[k+1] + E (u[k+1] - u[k]) / dt``.
    """

    dt: float
    Ad: np.ndarray
    B0: np.ndarray
    B1: np.ndarray


def discretize_foh(ss: StateSpace, dt: float) -> DiscreteFOH:
    """Van Loan's block exponential: expm([[A, B, 0], [0, 0, I], [0, 0, 0]] dt)."""
    if not (dt > 0 and np.isfinite(dt)):
        raise MotoVibError(f"dt: expected a finite step > 0 s, got {dt!r}")
    n, m = ss.n_states, ss.n_inputs
    blk = np.zeros((n + 2 * m, n + 2 * m))
    blk[:n, :n] = ss.A * dt
    blk[:n, n : n + m] = ss.B * dt
    blk[n : n + m, n + m :] = np.eye(m)
    E = linalg.expm(blk)
    Ad = E[:n, :n]
    gamma1 = E[:n, n : n + m]  # int_0^dt e^{A s} ds B
    gamma2 = E[:n, n + m :]  # int_0^dt e^{A s} (dt - s) ds B / dt
    return DiscreteFOH(dt, Ad, gamma1 - gamma2, gamma2)


@dataclass(frozen=True)
class ModalForm:
    """``A = V diag(lam) V^-1``, for discretising at any step without a matrix exponential."""

    lam: np.ndarray
    V: np.ndarray
    Vinv_B: np.ndarray
    Vinv: np.ndarray

    @classmethod
    def of(cls, ss: StateSpace) -> ModalForm | None:
        lam, V = np.linalg.eig(ss.A)
        if np.linalg.cond(V) > 1e8:  # (nearly) defective: use the block exponential instead
            return None
        Vinv = np.linalg.inv(V)
        return cls(lam, V, Vinv @ ss.B, Vinv)


def conjugate_pairs(lam: np.ndarray) -> list[tuple[int, int]]:
    """``(i, j)`` for each pole ``lam[i]`` above the real axis and its nearest unused conjugate ``lam[j]``."""
    pairs: list[tuple[int, int]] = []
    used: set[int] = set()
    for i in np.flatnonzero(lam.imag > 0):
        j = min((k for k in np.flatnonzero(lam.imag < 0) if k not in used),
                key=lambda k: abs(lam[k] - np.conj(lam[i])), default=None)
        if j is None:
            break
        used.add(int(j))
        pairs.append((int(i), int(j)))
    return pairs


def _foh_mode_weights(lam: np.ndarray, dt: float, out: np.ndarray | None = None) -> np.ndarray:
    """Rows ``e^{lam h}`` and the weights of ``u[k]`` and ``u[k+1]``, ``h (phi1 - phi2)`` and ``h phi2``,
    with ``phi1 = (e^z - 1)/z`` and ``phi2 = (phi1 - 1)/z`` at ``z = lam h`` (``out``: a (3, n) complex array)."""
    w = np.empty((3, lam.size), dtype=complex) if out is None else out
    z = lam * dt  # |z| >= 1e-5 for any stable model at any rate below 100 kHz
    em1 = np.expm1(z)  # expm1 keeps phi1 and phi2 accurate for small |z|
    phi1 = em1 / z
    np.add(em1, 1.0, out=w[0])
    np.subtract(phi1, 1.0, out=w[2])
    w[2] *= dt / z
    np.multiply(phi1, dt, out=w[1])
    w[1] -= w[2]
    return w


def foh_mode_weights_block(lam: np.ndarray, dt: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_foh_mode_weights` for many steps at once: ``(e, w0, w1)``, each (steps, modes)."""
    h = np.asarray(dt, dtype=float)[:, None]
    z = lam[None, :] * h
    em1 = np.expm1(z)
    phi1 = em1 / z
    w1 = (phi1 - 1.0) * (h / z)
    return em1 + 1.0, phi1 * h - w1, w1


def linear_recurrence(a: np.ndarray, b: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """``x[k] = a[k] x[k-1] + b[k]`` for k = 0..N-1 from ``x[-1] = x0``, every row at once.

    A Hillis-Steele scan over the affine maps ``x -> a x + b`` (composition is associative):
    log2(N) vectorised passes, only products of the step factors (|a| < 1 for a stable model), no
    division by them - so no growth of rounding error, whatever the fastest mode.
    """
    A, B = a.copy(), b.copy()
    B[0] += A[0] * x0
    s, n = 1, A.shape[0]
    while s < n:
        B[s:] = A[s:] * B[:-s] + B[s:]  # the right side is evaluated first: old values of the pass
        A[s:] = A[s:] * A[:-s]
        s *= 2
    return B


def discretize_foh_modal(modal: ModalForm, dt: float) -> DiscreteFOH:
    """The same FOH discretisation as :func:`discretize_foh`, per mode in closed form:
    ``e^{lam h}``, ``int_0^h e^{lam s} ds = h phi1(lam h)``, ``int_0^h e^{lam s}(h - s) ds / h = h phi2(lam h)``.
    """
    e, w0, w1 = _foh_mode_weights(modal.lam, dt)
    Ad = np.real((modal.V * e) @ modal.Vinv)
    B0 = np.real((modal.V * w0) @ modal.Vinv_B)
    B1 = np.real((modal.V * w1) @ modal.Vinv_B)
    return DiscreteFOH(dt, Ad, B0, B1)


def discretize_foh_by(ss: StateSpace, dt: float, modal: ModalForm | None) -> DiscreteFOH:
    """The FOH step of ``ss``: per mode in closed form when ``modal`` exists (~20 us), else Van Loan's
    block exponential (~0.5 ms; a (nearly) defective ``A`` has no usable modal form)."""
    return discretize_foh(ss, dt) if modal is None else discretize_foh_modal(modal, dt)


class ModalStepper:
    """FOH steps of any length mode by mode, without forming ``Ad, B0, B1`` (the recursion of
    :func:`discretize_foh_modal`): ``xi' = e^{lam h} xi + w0 (V^-1 B u0) + w1 (V^-1 B u1)``.

    O(n (n + m)) work a step instead of the O(n^2 (n + m)) of building the matrices - for step lengths
    met once (jittered stamps), where caching them cannot pay. One stacked product brings the state and
    both inputs into modal coordinates, another brings the new state and ``C x`` back.
    """

    def __init__(self, modal: ModalForm, C: np.ndarray) -> None:
        n, m = modal.Vinv_B.shape
        self.n, self.lam = n, modal.lam
        self._to_modal = np.zeros((3 * n, n + 2 * m), dtype=complex)  # [x; u0; u1] -> [xi; bu0; bu1]
        self._to_modal[:n, :n] = modal.Vinv
        self._to_modal[n : 2 * n, n : n + m] = modal.Vinv_B
        self._to_modal[2 * n :, n + m :] = modal.Vinv_B
        self._from_modal = np.vstack([modal.V, C @ modal.V])  # xi -> [x; C x]
        self._V, self._Vinv_B = modal.V, modal.Vinv_B
        self._w = np.empty((3, n), dtype=complex)

    def advance(self, x_u0_u1: np.ndarray, dt: float) -> np.ndarray:
        """``[Ad x + B0 u0 + B1 u1; C (...)]`` for the stacked ``[x; u0; u1]`` and step ``dt`` [s]."""
        w = _foh_mode_weights(self.lam, dt, self._w)
        terms = w * (self._to_modal @ x_u0_u1).reshape(3, self.n)
        return (self._from_modal @ terms.sum(axis=0)).real

    def end_input_response(self, du1: np.ndarray) -> np.ndarray:
        """``B1 du1`` of the last :meth:`advance`'s step: what changing its end input by ``du1`` adds to x."""
        return (self._V @ (self._w[2] * (self._Vinv_B @ du1))).real
