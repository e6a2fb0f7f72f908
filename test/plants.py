"""SYNTHETIC reference plants for tests, computed by methods independent of the code under test.

The road is an analytic multi-sine, and the plant's response is the exact periodic steady state
``sum_k Re(H(j w_k) a_k e^{j(w_k t + phi_k - pi/2)})`` from the impedance matrix (eq. 9), so it
involves no time discretisation at all (no inverse crime against the FOH engines). Everything here
is synthetic data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from moto_vib_ros.dynamics.frequency import node_displacement_frf
from moto_vib_ros.model import Model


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
        ``sqrt(2 G(f) df)``. Written here again, independently of ``moto_vib_ros.recording.samples``.
        """
        gd0 = {"A": 16e-6, "B": 64e-6, "C": 256e-6, "D": 1024e-6, "E": 4096e-6}[road_class]
        edges = np.geomspace(f_lo, f_hi, n + 1)
        f = np.sqrt(edges[:-1] * edges[1:]) * rng.uniform(0.99, 1.01, n)
        G = gd0 * (f / speed_m_s / 0.1) ** -2 / speed_m_s
        return cls(f, np.sqrt(2 * G * np.diff(edges)), rng.uniform(0, 2 * np.pi, n))

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.sin(2 * np.pi * np.multiply.outer(t, self.freqs) + self.phases) @ self.amps


def steady_state_road_plant(model: Model, roads: list[MultiSine], t: np.ndarray) -> dict[str, np.ndarray]:
    """SYNTHETIC: exact steady-state ``disp.*``, ``vel.*``, ``acc.*`` of every node at times ``t``."""
    out = {f"{q}.{n}": np.zeros(t.size) for q in ("disp", "vel", "acc") for n in model.node_names}
    for j, road in enumerate(roads):
        weights = np.zeros(len(roads))
        weights[j] = 1.0
        Z = node_displacement_frf(model, road.freqs, weights)  # (K, n) per metre of road j
        phasor = np.exp(1j * (2 * np.pi * np.multiply.outer(t, road.freqs) + road.phases - np.pi / 2))  # (N, K)
        jw = 1j * 2 * np.pi * road.freqs
        for q, factor in (("disp", 1.0), ("vel", jw), ("acc", jw**2)):
            resp = np.real((phasor * (road.amps * factor)) @ Z)  # (N, n)
            for i, name in enumerate(model.node_names):
                out[f"{q}.{name}"] += resp[:, i]
    return out
