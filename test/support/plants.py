"""SYNTHETIC reference plants for tests, computed by methods independent of the code under test.

The plant's netlist is its own (:class:`Plant`): masses and elements read from the model's data, or
from the model YAML with ``yaml`` directly, and ``M``, ``C``, ``K``, ``Bk``, ``Bc`` built here as sums of
element incidence outer products (the package stamps matrix entries in :mod:`moto_vib_ros.model.assembly`).
The road is an analytic multi-sine, and the plant's response is the exact periodic steady state
``sum_k Re(H(j w_k) a_k e^{j(w_k t + phi_k - pi/2)})`` from the impedance matrix (eq. 9), so it
involves no time discretisation at all (no inverse crime against the FOH engines). Everything here
is synthetic data.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml

PAPER_YAML = Path(__file__).resolve().parents[2] / "config" / "paper_model.yaml"


@dataclass(frozen=True)
class Plant:
    """SYNTHETIC plant netlist: node masses [kg], elements ``(name, a, b, k [N/m], c [N s/m])`` with ``b`` a
    node or a road input, the seat, head and rider nodes, gravity."""

    nodes: tuple[str, ...]
    mass: tuple[float, ...]
    elements: tuple[tuple[str, str, str, float, float], ...]
    inputs: tuple[str, ...]
    seat: str
    head: str
    rider: tuple[str, ...]
    gravity: float = 9.80665
    wheels: dict[str, str] = field(default_factory=dict)

    @classmethod
    def paper(cls) -> Plant:
        """The paper's netlist, read from ``config/paper_model.yaml`` by ``yaml`` (no package code)."""
        d = yaml.safe_load(PAPER_YAML.read_text())
        return cls(tuple(n["name"] for n in d["nodes"]), tuple(float(n["mass"]) for n in d["nodes"]),
                   tuple((e["name"], e["between"][0], e["between"][1], float(e["stiffness"]), float(e["damping"]))
                         for e in d["elements"]),
                   tuple(i["name"] for i in d["inputs"]), d["seat"], d["head"], tuple(d["rider"]),
                   float(d["gravity_m_s2"]), {i["name"]: i["wheel"] for i in d["inputs"]})

    @classmethod
    def from_model(cls, model) -> Plant:
        return cls(tuple(n.name for n in model.nodes), tuple(float(n.mass) for n in model.nodes),
                   tuple((e.name, e.a, e.b, float(e.stiffness), float(e.damping)) for e in model.elements),
                   tuple(i.name for i in model.inputs), model.seat, model.head, tuple(model.rider),
                   float(model.gravity), {i.name: i.wheel for i in model.inputs})

    def idx(self, node: str) -> int:
        return self.nodes.index(node)

    # -- changes a real bike may have (SYNTHETIC) ------------------------------------------------
    def element_changed(self, name: str, k_factor: float = 1.0, c_factor: float = 1.0) -> Plant:
        els = tuple((n, a, b, k * k_factor, c * c_factor) if n == name else (n, a, b, k, c)
                    for n, a, b, k, c in self.elements)
        assert els != self.elements, name
        return replace(self, elements=els)

    def element_added(self, a: str, b: str, k: float, c: float) -> Plant:
        return replace(self, elements=(*self.elements, (f"plant_{a}_{b}", a, b, k, c)))

    def node_added(self, name: str, mass: float, to: str, k: float, c: float) -> Plant:
        """A degree of freedom the model lacks: ``mass`` [kg] hung from node ``to`` on a spring-damper (carried
        by the rider when ``to`` is a rider segment: a backpack's inertia reaches the seat pad)."""
        rider = (*self.rider, name) if to in self.rider else self.rider
        return replace(self, nodes=(*self.nodes, name), mass=(*self.mass, mass), rider=rider,
                       elements=(*self.elements, (f"plant_{to}_{name}", to, name, k, c)))

    def mass_changed(self, node: str, factor: float) -> Plant:
        m = list(self.mass)
        m[self.idx(node)] *= factor
        return replace(self, mass=tuple(m))

    # -- matrices ---------------------------------------------------------------------------------
    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``M, C, K, Bk, Bc`` of ``M z'' + C z' + K z = Bk u + Bc u'``: ``K = sum k d d'`` with the element's
        incidence ``d = e_b - e_a`` (a road end contributes ``k e_a`` to ``Bk`` instead)."""
        n = len(self.nodes)
        M = np.diag(self.mass)
        C, K = np.zeros((n, n)), np.zeros((n, n))
        Bk, Bc = np.zeros((n, len(self.inputs))), np.zeros((n, len(self.inputs)))
        for _, a, b, k, c in self.elements:
            d = np.zeros(n)
            d[self.idx(a)] = -1.0
            if b in self.nodes:
                d[self.idx(b)] = 1.0
            else:
                j = self.inputs.index(b)
                Bk[self.idx(a), j] += k
                Bc[self.idx(a), j] += c
            K += k * np.outer(d, d)
            C += c * np.outer(d, d)
        return M, C, K, Bk, Bc

    def outputs(self, acc: np.ndarray, disp: np.ndarray | None = None, vel: np.ndarray | None = None
                ) -> dict[str, np.ndarray]:
        """Seat and head accelerations and the seat pad's force: the rider's inertia ``sum m_k a_k`` (eq. 14)
        less the force of any element joining a rider segment to the motorcycle elsewhere than at the seat
        (a backrest, the arms on the handlebar: ``disp``, ``vel`` of every node needed then)."""
        rider = [self.idx(r) for r in self.rider]
        force = acc[:, rider] @ np.asarray(self.mass)[rider]
        for _, a, b, k, c in self.elements:
            for r, o in ((a, b), (b, a)):
                if r in self.rider and o in self.nodes and o not in self.rider and o != self.seat:
                    assert disp is not None and vel is not None, "an element across the seat needs disp, vel"
                    i, j = self.idx(r), self.idx(o)
                    force = force + k * (disp[:, i] - disp[:, j]) + c * (vel[:, i] - vel[:, j])
        return {"seat": acc[:, self.idx(self.seat)], "head": acc[:, self.idx(self.head)], "force": force}


CHUNK = 1024  # samples of a uniform grid evaluated from one phasor per line


def uniform_step(t: np.ndarray) -> float | None:
    """The step [s] of ``t`` when it is a long uniform grid (every time within round-off of ``t0 + i h``)."""
    flat = t.reshape(-1)
    n = flat.size
    if n < 4 * CHUNK:
        return None
    h = (flat[-1] - flat[0]) / (n - 1)
    grid = flat[0] + np.arange(n) * h
    ok = h > 0 and np.max(np.abs(flat - grid)) <= 1e-12 * max(1.0, float(np.max(np.abs(flat))))
    return float(h) if ok else None


def sum_of_lines(t: np.ndarray | float, w: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """``sum_k coef[k] exp(j w[k] t)`` at times ``t`` [s] (``coef`` of shape ``(K,)`` or ``(K, m)``: a result of
    ``t.shape`` or ``t.shape + (m,)``), every term to round-off of its own exponential.

    On a uniform grid the exponentials of one chunk of CHUNK samples are ``exp(j w T_c) exp(j w i h)``: one
    table of ``exp(j w i h)`` and one complex matrix product, not ``N x K`` exponentials; elsewhere chunk by
    chunk."""
    t = np.asarray(t, dtype=float)
    coef = np.asarray(coef, dtype=complex)
    flat = t.reshape(-1)
    n = flat.size
    c2 = coef.reshape(w.size, -1)  # (K, m)
    m = c2.shape[1]
    h = uniform_step(flat)
    if h is not None:
        starts = flat[0] + np.arange(0, n, CHUNK) * h
        per_chunk = np.exp(1j * np.multiply.outer(starts, w))  # (chunks, K)
        table = np.exp(1j * np.multiply.outer(np.arange(CHUNK) * h, w))  # (CHUNK, K)
        lines = (per_chunk.T[:, :, None] * c2[:, None, :]).reshape(w.size, -1)  # (K, chunks m)
        out = (table @ lines).reshape(CHUNK, -1, m).transpose(1, 0, 2).reshape(-1, m)[:n]
    else:
        parts = [np.exp(1j * np.multiply.outer(flat[i:i + CHUNK], w)) @ c2 for i in range(0, n, CHUNK)]
        out = np.concatenate(parts) if parts else np.zeros((0, m), complex)
    return out.reshape(t.shape + coef.shape[1:])


def motion_of_lines(t: np.ndarray, w: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(disp, vel, acc)``, each ``(N, n)``: the real parts of ``sum_k z[k] e^{j w_k t}`` and of its first two
    time derivatives (``z``: ``(K, n)`` complex displacement phasors), from one :func:`sum_of_lines`."""
    n = z.shape[1]
    both = sum_of_lines(t, w, np.concatenate([z, 1j * w[:, None] * z, -(w**2)[:, None] * z], axis=1))
    return np.real(both[:, :n]), np.real(both[:, n:2 * n]), np.real(both[:, 2 * n:])


def as_plant(model_or_plant) -> Plant:
    return model_or_plant if isinstance(model_or_plant, Plant) else Plant.from_model(model_or_plant)


@dataclass(frozen=True)
class MultiSine:
    """SYNTHETIC road: sum of sines, amplitudes shaped like a road (displacement ~ 1/f)."""

    freqs: np.ndarray
    amps: np.ndarray
    phases: np.ndarray

    @classmethod
    def random(cls, rng: np.random.Generator, f_lo: float = 0.3, f_hi: float = 20.0, n: int = 60,
               rms_m: float = 2e-3) -> MultiSine:
        f = np.geomspace(f_lo, f_hi, n) * rng.uniform(0.97, 1.03, n)
        amps = 1.0 / f
        amps *= rms_m / np.sqrt(0.5 * np.sum(amps**2))
        return cls(f, amps, rng.uniform(0, 2 * np.pi, n))

    @classmethod
    def iso8608(cls, rng: np.random.Generator, road_class: str, speed_m_s: float, f_lo: float = 0.4,
                f_hi: float = 22.0, n: int = 120) -> MultiSine:
        """SYNTHETIC ISO 8608 road (waviness w = 2) met at ``speed_m_s``: temporal PSD ``Gd(f/v) / v``.

        ``Gd(n) = Gd(n0) (n / n0)^-2`` with ``n0`` = 0.1 cycle/m and the class's geometric mean
        ``Gd(n0)`` (A 16e-6 ... E 4096e-6 m^3); one line per log-spaced band ``df``, amplitude
        ``sqrt(2 G(f) df)``. Written here again, independently of ``moto_vib_ros.synthetic.sample_bags``.
        """
        gd0 = {"A": 16e-6, "B": 64e-6, "C": 256e-6, "D": 1024e-6, "E": 4096e-6}[road_class]
        edges = np.geomspace(f_lo, f_hi, n + 1)
        f = np.sqrt(edges[:-1] * edges[1:]) * rng.uniform(0.99, 1.01, n)
        G = gd0 * (f / speed_m_s / 0.1) ** -2 / speed_m_s
        return cls(f, np.sqrt(2 * G * np.diff(edges)), rng.uniform(0, 2 * np.pi, n))

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if uniform_step(t) is not None:
            return np.imag(sum_of_lines(t, 2 * np.pi * self.freqs, self.amps * np.exp(1j * self.phases)))
        flat = t.reshape(-1)  # e.g. a distance met at varying speed: the sines themselves, chunk by chunk
        parts = [np.sin(2 * np.pi * np.multiply.outer(flat[i:i + CHUNK], self.freqs) + self.phases) @ self.amps
                 for i in range(0, flat.size, CHUNK)]
        return (np.concatenate(parts) if parts else np.zeros(0)).reshape(t.shape)

    def plus(self, other: MultiSine) -> MultiSine:
        return MultiSine(np.concatenate([self.freqs, other.freqs]), np.concatenate([self.amps, other.amps]),
                         np.concatenate([self.phases, other.phases]))


def steady_state_road_plant(model, roads: list[MultiSine], t: np.ndarray) -> dict[str, np.ndarray]:
    """SYNTHETIC: exact steady-state ``disp.*``, ``vel.*``, ``acc.*`` of every node at times ``t``."""
    plant = as_plant(model)
    M, C, K, Bk, Bc = plant.matrices()
    out = {f"{q}.{n}": np.zeros(t.size) for q in ("disp", "vel", "acc") for n in plant.nodes}
    for j, road in enumerate(roads):
        w = 2 * np.pi * road.freqs
        # Z(jw) z = (Bk + jw Bc) u: one solve per line, displacement per metre of road j
        Z = np.array([np.linalg.solve(-wk**2 * M + 1j * wk * C + K, Bk[:, j] + 1j * wk * Bc[:, j]) for wk in w])
        line = road.amps * np.exp(1j * (road.phases - np.pi / 2))
        for q, resp in zip(("disp", "vel", "acc"), motion_of_lines(t, w, line[:, None] * Z), strict=True):
            for i, name in enumerate(plant.nodes):
                out[f"{q}.{name}"] += resp[:, i]
    return out
