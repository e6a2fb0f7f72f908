"""SYNTHETIC reference plants richer than the model, for the diagnosis tests.

Each plant carries one physical effect and is computed by a method independent of the code under
test: linear effects as the exact periodic steady state from the impedance matrix (no time
discretisation), nonlinear element effects by classical RK4 in physical coordinates ``[z, z']`` at
2 kHz (the code under test uses exact FOH steps of another state, ``w = z' - M^-1 Bc u``), followed by
anti-aliased decimation to each sensor's rate. The effect's own force law is written here again, not
imported. The bag records only what a lab would have: no effect is declared to the code under test.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from plants import MultiSine
from scipy import signal

from moto_vib_ros import topics as T
from moto_vib_ros.model import Model, assemble
from moto_vib_ros.recording.samples import T0_S, write_input_bag

PLANT_RATE_HZ = 2000.0
ACCEL_NOISE, FORCE_NOISE, ROAD_NOISE = 0.03, 2.0, 0.2e-3  # the realistic sensor noise


def shifted(road: MultiSine, delay_s: float) -> MultiSine:
    """The same profile met ``delay_s`` later."""
    return MultiSine(road.freqs, road.amps, road.phases - 2 * np.pi * road.freqs * delay_s)


def _ends(model: Model, element: str) -> tuple[int | None, int]:
    el = model.element(element)
    idx = {n: i for i, n in enumerate(model.node_names)}
    if el.b in model.input_names:
        return None, idx[el.a]
    return idx[el.a], idx[el.b]


def steady_state_plant(model: Model, front: MultiSine, rear: MultiSine, t: np.ndarray,
                       node_force: tuple[str, MultiSine] | None = None) -> dict[str, np.ndarray]:
    """SYNTHETIC exact steady state: node accelerations from ``Z(jw) z = F`` for road and force inputs."""
    mats = assemble(model)
    acc = np.zeros((t.size, len(model.nodes)))
    sources = [(front, mats.Bk[:, 0] + 0j, mats.Bc[:, 0]), (rear, mats.Bk[:, 1] + 0j, mats.Bc[:, 1])]
    for road, bk, bc in sources:
        for f, a, ph in zip(road.freqs, road.amps, road.phases, strict=True):
            w = 2 * np.pi * f
            Z = -w**2 * mats.M + 1j * w * mats.C + mats.K
            z = np.linalg.solve(Z, bk + 1j * w * bc)  # per metre of road, sin -> phasor e^{j(wt+ph-pi/2)}
            acc += np.real(np.outer(np.exp(1j * (w * t + ph - np.pi / 2)), -w**2 * z * a))
    if node_force is not None:
        node, force = node_force
        e = np.zeros(len(model.nodes))
        e[model.node_index(node)] = 1.0
        for f, a, ph in zip(force.freqs, force.amps, force.phases, strict=True):
            w = 2 * np.pi * f
            z = np.linalg.solve(-w**2 * mats.M + 1j * w * mats.C + mats.K, e + 0j)
            acc += np.real(np.outer(np.exp(1j * (w * t + ph - np.pi / 2)), -w**2 * z * a))
    return _outputs(model, acc)


def _outputs(model: Model, acc: np.ndarray) -> dict[str, np.ndarray]:
    rider = [model.node_index(r) for r in model.rider]
    return {"seat": acc[:, model.node_index(model.seat)], "head": acc[:, model.node_index(model.head)],
            "force": acc[:, rider] @ model.masses[rider]}


def rk4_plant(model: Model, front: MultiSine, rear: MultiSine, t: np.ndarray, element: str,
              tension: Callable[[float, float], float]) -> dict[str, np.ndarray]:
    """SYNTHETIC: RK4 at ``PLANT_RATE_HZ`` of ``M z'' + C z' + K z = Bk u + Bc u' + extra tension``.

    ``tension(e, v)`` is the element's extra tension beyond its linear spring-damper (elongation
    ``e`` = upper minus lower end, ``v`` its rate); it pulls the upper end down and the lower end up.
    """
    mats = assemble(model)
    n = len(model.nodes)
    Minv = 1.0 / np.diag(mats.M)
    lo, up = _ends(model, element)
    j_in = model.input_names.index(model.element(element).b) if lo is None else None
    h = 1.0 / PLANT_RATE_HZ
    th = t[0] + np.arange(2 * (t.size - 1) + 1) * (h / 2)  # the RK4 stage times
    if abs((t[1] - t[0]) - h) > 1e-12:
        raise ValueError("rk4_plant: t must be on the plant grid")
    u = np.column_stack([front(th), rear(th)])
    du = np.column_stack([_derivative(front, th), _derivative(rear, th)])
    # x = [z, z']: x' = A x + b(t) + w g(e, v), with e = [z_up - z_lo] and v its rate
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv[:, None] * mats.K, -Minv[:, None] * mats.C]])
    b = np.hstack([np.zeros((th.size, n)), (u @ mats.Bk.T + du @ mats.Bc.T) * Minv])
    w = np.zeros(2 * n)
    w[n + up] = -Minv[up]  # the tension pulls the upper end down ...
    ce = np.zeros(2 * n)
    ce[up] = 1.0
    if lo is not None:
        w[n + lo] = Minv[lo]  # ... and the lower end up
        ce[lo] = -1.0
        e_in = np.zeros(th.size)
        v_in = np.zeros(th.size)
    else:  # the lower end is the road
        e_in, v_in = -u[:, j_in], -du[:, j_in]
    cv = np.roll(ce, n)

    def rhs(x: np.ndarray, k: int) -> np.ndarray:
        return A @ x + b[k] + w * tension(float(ce @ x + e_in[k]), float(cv @ x + v_in[k]))

    x = np.concatenate([np.linalg.solve(mats.K, (u[0] @ mats.Bk.T)), np.zeros(n)])
    acc = np.empty((t.size, n))
    for i in range(t.size):
        k = 2 * i
        a1 = rhs(x, k)
        acc[i] = a1[n:]
        if i == t.size - 1:
            break
        a2 = rhs(x + 0.5 * h * a1, k + 1)
        a3 = rhs(x + 0.5 * h * a2, k + 1)
        a4 = rhs(x + h * a3, k + 2)
        x = x + (h / 6) * (a1 + 2 * a2 + 2 * a3 + a4)
    return _outputs(model, acc)


def _derivative(road: MultiSine, t: np.ndarray) -> np.ndarray:
    w = 2 * np.pi * road.freqs
    return np.cos(np.multiply.outer(t, w) + road.phases) @ (road.amps * w)


def write_ride(path: Path, model: Model, out: dict[str, np.ndarray], t: np.ndarray, front: MultiSine,
               rear: MultiSine | None, rates: dict[str, float], seed: int, speed: float | None = None,
               stamp_offsets: dict[str, float] | None = None, warmup_s: float = 0.0) -> Path:
    """SYNTHETIC bag: decimate the plant outputs to each sensor's rate, add noise, gravity and weight.

    ``stamp_offsets`` shifts a stream's stamps (a sensor clock that runs late by that much).
    """
    rng = np.random.default_rng(seed)
    g = model.gravity
    weight = g * sum(model.masses[model.node_index(r)] for r in model.rider)
    fine = 1.0 / (t[1] - t[0])
    keep = t >= t[0] + warmup_s
    streams: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    offsets = stamp_offsets or {}
    for key, topic, noise, bias in (("seat", T.IMU_SEAT, ACCEL_NOISE, g), ("head", T.IMU_HEAD, ACCEL_NOISE, g),
                                    ("force", T.SEAT_FORCE, FORCE_NOISE, weight)):
        rate = rates[topic]
        factor = round(fine / rate)
        v = signal.resample_poly(out[key][keep], 1, factor) if factor > 1 else out[key][keep]
        ts = t[keep][::factor][: v.size]
        streams[topic] = (T0_S + ts + offsets.get(topic, 0.0), v + bias + rng.normal(0, noise, v.size))
    for topic, road in ((T.ROAD_FRONT, front), (T.ROAD_REAR, rear)):
        if road is None:
            continue
        ts = np.arange(t[keep][0], t[-1], 1.0 / rates[topic])
        streams[topic] = (T0_S + ts + offsets.get(topic, 0.0), road(ts) + rng.normal(0, ROAD_NOISE, ts.size))
    if speed is not None:
        ts = np.arange(t[keep][0], t[-1], 0.1)
        streams[T.SPEED] = (T0_S + ts, np.full(ts.size, speed))
    return write_input_bag(path, streams, "SYNTHETIC test ride from test/effect_plants.py (one undeclared effect)")
