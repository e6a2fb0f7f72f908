"""SYNTHETIC reference plants richer than the model, for the diagnosis tests.

Each plant carries its effects in its own netlist and code (:class:`plants.Plant`: its own ``M``, ``C``,
``K``; element changes, added elements and mass changes are edits of that netlist, never package
effects) and is computed by a method independent of the code under test: linear plants as the exact
periodic steady state from the impedance matrix (no time discretisation), nonlinear element laws and
node forces by classical RK4 in physical coordinates ``[z, z']`` at 2 kHz (the code under test uses
exact FOH steps of another state, ``w = z' - M^-1 Bc u``), followed by anti-aliased decimation (polyphase,
also at non-integer rate ratios) to each sensor's rate. Force laws are written in the tests, not
imported. The bag records only what a lab would have: no effect is declared to the code under test.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np
from scipy import signal

from moto_vib_ros import topics as T
from moto_vib_ros.synthetic.sample_bags import T0_S, write_input_bag

from support.plants import MultiSine, Plant, as_plant, motion_of_lines, sum_of_lines
from support.rk4_loop import compiled_rk4

PLANT_RATE_HZ = 2000.0
ACCEL_NOISE, FORCE_NOISE, ROAD_NOISE = 0.03, 2.0, 0.2e-3  # realistic sensor noise

Tension = Callable[[float, float], float]


def shifted(road: MultiSine, delay_s: float) -> MultiSine:
    """The same profile met ``delay_s`` later."""
    return MultiSine(road.freqs, road.amps, road.phases - 2 * np.pi * road.freqs * delay_s)


def rear_track(road: MultiSine, delay_s: float, rng: np.random.Generator, fraction: float = 0.1) -> MultiSine:
    """SYNTHETIC rear road: the front's profile ``delay_s`` later plus a track of its own (the rear tyre
    does not run exactly in the front's rut), ``fraction`` of the front's rms, at other frequencies."""
    own = MultiSine(road.freqs * rng.uniform(0.98, 1.02, road.freqs.size), road.amps * fraction,
                    rng.uniform(0, 2 * np.pi, road.freqs.size))
    return shifted(road, delay_s).plus(own)


def _sources(plant: Plant, front: MultiSine, rear: MultiSine) -> list[tuple[MultiSine, int]]:
    return [(front, 0), (rear, 1)]


def steady_state_plant(plant: Plant, front: MultiSine, rear: MultiSine, t: np.ndarray,
                       node_force: tuple[str, MultiSine] | None = None) -> dict[str, np.ndarray]:
    """SYNTHETIC exact steady state: node accelerations from ``Z(jw) z = F`` for road and force inputs."""
    plant = as_plant(plant)
    return plant.outputs(*_steady_state(plant, front, rear, t, node_force))


def switched_plant(stages: Sequence[tuple[float, Plant]], front: MultiSine, rear: MultiSine,
                   t: np.ndarray) -> dict[str, np.ndarray]:
    """SYNTHETIC exact response of a plant whose netlist changes during the ride (a rider who sits otherwise):
    ``stages`` are ``(from_s, plant)`` in time order, the first from the start (its steady state), positions and
    velocities continuous through each change. After a change the plant's steady state plus its free response
    to the state it took over less that steady state (the plant's modes by eigendecomposition: no time step
    anywhere). At the instant of a change an acceleration jumps; its value there is the limit from before."""
    plants = [as_plant(p) for _, p in stages]
    starts = [s for s, _ in stages]
    n = len(plants[0].nodes)
    cuts = [0, *(int(np.searchsorted(t, s, side="right")) for s in starts[1:]), t.size]
    pieces: dict[str, list[np.ndarray]] = {}
    x_free: tuple[np.ndarray, np.ndarray, float] | None = None  # (q0, modes, since) of the running plant's free part
    for i, plant in enumerate(plants):
        tt = t[cuts[i]:cuts[i + 1]]
        M, C, K, _, _ = plant.matrices()
        Minv = np.linalg.inv(M)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
        lam, V = np.linalg.eig(A)
        q0 = np.zeros(2 * n, complex)
        if i:
            at = np.array([starts[i]])
            _, d_prev, v_prev = _steady_state(plants[i - 1], front, rear, at)
            x_prev = np.concatenate([d_prev[0], v_prev[0]])
            if x_free is not None:  # the plant before's own free response at this change
                q_prev, (lam_p, V_p), since = x_free
                x_prev = x_prev + np.real(V_p @ (np.exp(lam_p * (starts[i] - since)) * q_prev))
            _, d_new, v_new = _steady_state(plant, front, rear, at)
            q0 = np.linalg.solve(V, x_prev - np.concatenate([d_new[0], v_new[0]]))
            x_free = (q0, (lam, V), starts[i])
        acc, disp, vel = _steady_state(plant, front, rear, tt)
        if i:
            e = np.exp(np.outer(lam, tt - starts[i])) * q0[:, None]
            dx, ddx = np.real(V @ e), np.real((V * lam) @ e)
            acc, disp, vel = acc + ddx[n:].T, disp + dx[:n].T, vel + dx[n:].T
        for key, v in plant.outputs(acc, disp, vel).items():
            pieces.setdefault(key, []).append(v)
    return {key: np.concatenate(v) for key, v in pieces.items()}


def _steady_state(plant: Plant, front: MultiSine, rear: MultiSine, t: np.ndarray,
                  node_force: tuple[str, MultiSine] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Node accelerations, displacements and velocities of the steady state."""
    M, C, K, Bk, Bc = plant.matrices()
    n = len(plant.nodes)
    lines: list[tuple[float, complex, np.ndarray]] = []  # (w, a e^{j(phi - pi/2)}, displacement per unit)
    for road, j in _sources(plant, front, rear):
        for f, a, ph in zip(road.freqs, road.amps, road.phases, strict=True):
            w = 2 * np.pi * f
            z = np.linalg.solve(-w**2 * M + 1j * w * C + K, Bk[:, j] + 1j * w * Bc[:, j])
            lines.append((w, a * np.exp(1j * (ph - np.pi / 2)), z))
    if node_force is not None:
        node, force = node_force
        e = np.zeros(n)
        e[plant.idx(node)] = 1.0
        for f, a, ph in zip(force.freqs, force.amps, force.phases, strict=True):
            w = 2 * np.pi * f
            lines.append((w, a * np.exp(1j * (ph - np.pi / 2)), np.linalg.solve(-w**2 * M + 1j * w * C + K, e + 0j)))
    if not lines:
        return np.zeros((t.size, n)), np.zeros((t.size, n)), np.zeros((t.size, n))
    w = np.array([x[0] for x in lines])
    disp, vel, acc = motion_of_lines(t, w, np.array([x[1] * x[2] for x in lines]))
    return acc, disp, vel


# Long: the plant's netlist, its laws' terms and the RK4 loop are one derivation, read top to bottom.
def rk4_plant(plant: Plant, front: MultiSine | TravelledRoad, rear: MultiSine | TravelledRoad, t: np.ndarray,
              element: str | None = None,
              tension: Tension | None = None, *, tensions: Mapping[str, Tension] | None = None,
              timed_tensions: Mapping[str, Callable[[float, float, float], float]] | None = None,
              node_forces: Sequence[tuple[str, Callable[[float], float]]] = (),
              rate_hz: float = PLANT_RATE_HZ, compiled: bool = True) -> dict[str, np.ndarray]:
    """SYNTHETIC: RK4 at ``rate_hz`` of ``M z'' + C z' + K z = Bk u + Bc u' + extra tensions + forces``.

    A law whose slope on a light node is steep needs a finer step than PLANT_RATE_HZ: RK4 chatters once
    h x slope / mass nears its stability bound (60 N of friction 4 mm/s wide on the 2 kg seat node: 2.4 at
    2 kHz, the seat's band-passed acceleration 3.5 x the 8 kHz solution's).

    ``tensions[element](e, v)`` is an element's extra tension beyond its linear spring-damper (elongation
    ``e`` = second end minus first, ``v`` its rate; a road end is the lower one); it pulls the second end
    down and the first up. ``timed_tensions[element](e, v, t)``: the same, of plant time too (a damper that
    heats during the ride). ``node_forces``: ``(node, f(t))`` exogenous forces [N] (``t`` from 0).
    ``compiled``: the loop compiled by numba where the laws compile (:mod:`support.rk4_loop`), else in Python.
    """
    plant = as_plant(plant)
    laws: dict[str, Callable[..., float]] = dict(tensions or {})
    if element is not None:
        laws[element] = tension  # type: ignore[assignment]
    timed = set(timed_tensions or {})
    laws.update(timed_tensions or {})
    M, C, K, Bk, Bc = plant.matrices()
    n = len(plant.nodes)
    Minv = 1.0 / np.diag(M)
    h = 1.0 / rate_hz
    if abs((t[1] - t[0]) - h) > 1e-12:
        raise ValueError("rk4_plant: t must be on the plant grid (rate_hz)")
    th = t[0] + np.arange(2 * (t.size - 1) + 1) * (h / 2)  # the RK4 stage times
    u = np.column_stack([front(th), rear(th)])
    du = np.column_stack([_derivative(front, th), _derivative(rear, th)])
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv[:, None] * K, -Minv[:, None] * C]])
    b = np.hstack([np.zeros((th.size, n)), (u @ Bk.T + du @ Bc.T) * Minv])
    for node, fn in node_forces:
        b[:, n + plant.idx(node)] += np.array([fn(x) for x in th]) * Minv[plant.idx(node)]
    terms = []
    by_name = {e[0]: e for e in plant.elements}
    for name, law in laws.items():
        _, a, bb, _, _ = by_name[name]
        w = np.zeros(2 * n)
        ce = np.zeros(2 * n)
        if bb in plant.nodes:
            lo, up = plant.idx(a), plant.idx(bb)
            w[n + lo], ce[lo] = Minv[lo], -1.0  # ... and pulls the lower end up
            e_in = np.zeros(th.size)
            v_in = np.zeros(th.size)
        else:  # the lower end is the road
            up, j = plant.idx(a), plant.inputs.index(bb)
            e_in, v_in = -u[:, j], -du[:, j]
        w[n + up] = -Minv[up]  # the tension pulls the upper end down
        ce[up] = 1.0
        terms.append((w, ce, np.roll(ce, n), e_in, v_in, law))
    of_time = [name in timed for name in laws]

    def rhs(x: np.ndarray, k: int) -> np.ndarray:
        out = A @ x + b[k]
        for (w, ce, cv, e_in, v_in, law), at in zip(terms, of_time, strict=True):
            e, v = float(ce @ x + e_in[k]), float(cv @ x + v_in[k])
            out += w * (law(e, v, float(th[k] - t[0])) if at else law(e, v))
        return out

    x = np.concatenate([np.linalg.solve(K, (u[0] @ Bk.T)), np.zeros(n)])
    if compiled and (done := compiled_rk4(A, b, terms, x, h, t.size, th - t[0], of_time)) is not None:
        return plant.outputs(*done)
    acc, disp, vel = np.empty((t.size, n)), np.empty((t.size, n)), np.empty((t.size, n))
    for i in range(t.size):
        k = 2 * i
        a1 = rhs(x, k)
        acc[i], disp[i], vel[i] = a1[n:], x[:n], x[n:]
        if i == t.size - 1:
            break
        a2 = rhs(x + 0.5 * h * a1, k + 1)
        a3 = rhs(x + 0.5 * h * a2, k + 1)
        a4 = rhs(x + h * a3, k + 2)
        x = x + (h / 6) * (a1 + 2 * a2 + 2 * a3 + a4)
    return plant.outputs(acc, disp, vel)


def _derivative(road: MultiSine | TravelledRoad, t: np.ndarray) -> np.ndarray:
    if isinstance(road, TravelledRoad):
        return road.derivative(t)
    w = 2 * np.pi * road.freqs
    return np.real(sum_of_lines(t, w, road.amps * w * np.exp(1j * road.phases)))


@dataclass(frozen=True)
class TravelledRoad:
    """SYNTHETIC road met along a ride of varying speed: ``profile`` over distance (its ``freqs`` in cycles/m),
    met by a tyre ``behind_m`` behind the front one, the distance ``x(t)`` [m] and speed ``v(t)`` [m/s] in
    closed form (the package integrates the measured speed; these do not)."""

    profile: MultiSine
    distance: Callable[[np.ndarray], np.ndarray]
    speed: Callable[[np.ndarray], np.ndarray]
    behind_m: float = 0.0

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        return self.profile(self.distance(np.asarray(t, float)) - self.behind_m)

    def derivative(self, t: np.ndarray) -> np.ndarray:
        return _derivative(self.profile, self.distance(t) - self.behind_m) * self.speed(t)


def sinusoidal_speed(mean_m_s: float, swing_m_s: float, period_s: float, phase: float = 0.0
                     ) -> tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], np.ndarray]]:
    """SYNTHETIC speed ``v = mean + swing sin(2 pi t / period + phase)`` and its distance from t = 0."""
    w = 2 * np.pi / period_s

    def v(t: np.ndarray) -> np.ndarray:
        return mean_m_s + swing_m_s * np.sin(w * np.asarray(t, float) + phase)

    def x(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, float)
        return mean_m_s * t + swing_m_s / w * (np.cos(phase) - np.cos(w * t + phase))

    return v, x


def ramp_speed(start_m_s: float, accel_m_s2: float
               ) -> tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], np.ndarray]]:
    """SYNTHETIC speed ``v = start + a t`` (accelerating, or braking for a < 0) and its distance from t = 0."""
    return (lambda t: start_m_s + accel_m_s2 * np.asarray(t, float),
            lambda t: start_m_s * np.asarray(t, float) + 0.5 * accel_m_s2 * np.asarray(t, float) ** 2)


def _decimate(x: np.ndarray, fine: float, rate: float) -> np.ndarray:
    """Anti-aliased polyphase resampling from ``fine`` to ``rate`` (a rational ratio, not only integer)."""
    r = Fraction(rate / fine).limit_denominator(1000)
    return signal.resample_poly(x, r.numerator, r.denominator) if r != 1 else x


DRIFT_CORNER_HZ = 0.2  # a MEMS sensor's bias drift: below the 0.5-20 Hz band, its 1/f tail reaching in


def _coloured(rng: np.random.Generator, n: int, rate: float, std: float) -> np.ndarray:
    """SYNTHETIC sensor noise: half white, half drift (a first-order low-pass at ``DRIFT_CORNER_HZ``), ``std``
    in all."""
    white = rng.normal(0, 1, n)
    b, a = signal.butter(1, DRIFT_CORNER_HZ / (rate / 2))
    red = signal.lfilter(b, a, rng.normal(0, 1, n))
    red /= max(float(np.std(red)), 1e-12)
    return std * (white + red) / np.sqrt(2.0)


# Long: every stream's sensor model (rate, noise, clock, filter) applied in the order a sensor applies it.
def write_ride(path: Path, plant: Plant, out: dict[str, np.ndarray], t: np.ndarray, front: MultiSine | TravelledRoad,
               rear: MultiSine | None, rates: dict[str, float], seed: int,
               speed: float | Callable[[np.ndarray], np.ndarray] | None = None,
               stamp_offsets: dict[str, float] | None = None, warmup_s: float = 0.0, jitter_s: float = 0.0,
               coloured: bool = False, label: str = "one undeclared effect",
               sensor_gains: dict[str, float | Callable[[np.ndarray], np.ndarray]] | None = None,
               sensor_lowpass: dict[str, tuple[int, float] | tuple[int, float, str]] | None = None,
               clock_rates_ppm: dict[str, float] | None = None) -> Path:
    """SYNTHETIC bag: resample the plant outputs to each sensor's rate, add noise, gravity and weight.

    ``stamp_offsets`` shifts a stream's stamps (a sensor clock that runs late by that much); ``jitter_s``
    adds Gaussian jitter of that std to every stamp; ``coloured`` makes half the sensor noise's variance drift;
    ``sensor_gains`` makes a sensor read that many times what it senses, gravity or weight included (a
    calibration error; a function of plant time: one that drifts), before its own noise; ``sensor_lowpass``
    {topic: (order, cutoff_hz[, 'bessel'])} makes it read through a digital Butterworth (or Bessel) low-pass
    (a MEMS DLPF) running at the plant's fine rate, or {topic: (N, R, 'average')} through the mean of its last
    N samples at an internal rate R [Hz] (an IMU's sample averaging; R a divisor of the fine rate), settled
    on gravity or weight at the start, before its output is resampled to the sensor's rate; ``clock_rates_ppm``
    makes a stream's logger clock run that many ppm fast from the plant's start.
    """
    plant = as_plant(plant)
    rng = np.random.default_rng(seed)
    g = plant.gravity
    weight = g * sum(plant.mass[plant.idx(r)] for r in plant.rider)
    fine = 1.0 / (t[1] - t[0])
    keep = t >= t[0] + warmup_s
    streams: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    offsets = stamp_offsets or {}

    def noise(n: int, rate: float, std: float) -> np.ndarray:
        return _coloured(rng, n, rate, std) if coloured else rng.normal(0, std, n)

    def stamps(ts: np.ndarray, topic: str) -> np.ndarray:
        # a logger clock of its own: started offsets[topic] late, running clock_rates_ppm[topic] fast
        clock = ts + (clock_rates_ppm or {}).get(topic, 0.0) * 1e-6 * (ts - t[0])
        return T0_S + clock + offsets.get(topic, 0.0) + (rng.normal(0, jitter_s, ts.size) if jitter_s else 0.0)

    for key, topic, std, bias in (("seat", T.IMU_SEAT, ACCEL_NOISE, g), ("head", T.IMU_HEAD, ACCEL_NOISE, g),
                                  ("force", T.SEAT_FORCE, FORCE_NOISE, weight)):
        rate = rates[topic]
        sensed = out[key][keep]
        if topic in (sensor_lowpass or {}):
            order, fc, *kind = sensor_lowpass[topic]  # type: ignore[index]
            if kind == ["average"]:  # (N, R, 'average'): the mean of the last N samples of an internal rate R
                taps = np.full(round(order * fine / fc), 1.0 / round(order * fine / fc))
                sensed = signal.lfilter(taps, 1.0, sensed + bias, zi=signal.lfilter_zi(taps, 1.0) * bias)[0] - bias
            else:
                sos = (signal.bessel(order, fc, norm="mag", fs=fine, output="sos") if kind == ["bessel"] else
                       signal.butter(order, fc, fs=fine, output="sos"))
                sensed = signal.sosfilt(sos, sensed + bias, zi=signal.sosfilt_zi(sos) * bias)[0] - bias
        v = _decimate(sensed, fine, rate)
        ts = t[keep][0] + np.arange(v.size) / rate
        inside = ts <= t[-1]
        ts, v = ts[inside], v[inside]
        gain = (sensor_gains or {}).get(topic, 1.0)
        reads = (gain(ts) if callable(gain) else gain) * (v + bias)  # a gain of plant time drifts
        streams[topic] = (stamps(ts, topic), reads + noise(v.size, rate, std))
    for topic, road in ((T.ROAD_FRONT, front), (T.ROAD_REAR, rear)):
        if road is None:
            continue
        ts = np.arange(t[keep][0], t[-1], 1.0 / rates[topic])
        streams[topic] = (stamps(ts, topic), road(ts) + noise(ts.size, rates[topic], ROAD_NOISE))
    if callable(speed):  # a varying speed: a 10 Hz wheel-speed sensor with 0.03 m/s of noise
        ts = np.arange(t[keep][0], t[-1], 0.1)
        streams[T.SPEED] = (T0_S + ts, speed(ts) + rng.normal(0, 0.03, ts.size))
    elif speed is not None:
        ts = np.arange(t[keep][0], t[-1], 0.1)
        streams[T.SPEED] = (T0_S + ts, np.full(ts.size, speed))
    return write_input_bag(path, streams, f"SYNTHETIC test ride from test/support/effect_plants.py ({label})")


def ride_changed_mid_ride(path: Path, rng: np.random.Generator, element: str, factors: tuple[float, float],
                          at_s: float, duration_s: float, rates: dict[str, float], seed: int, label: str) -> Path:
    """SYNTHETIC bag of the paper's plant whose ``element``'s k and c change by ``factors`` at ``at_s`` (a rider
    who sits otherwise), solved exactly through the change (:func:`switched_plant`), on a multisine road
    from ``rng`` (0.4-22 Hz, 4 mm r.m.s.; the rear wheel meets it 0.15 s later)."""
    plant = Plant.paper()
    front = MultiSine.random(rng, f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
    rear = shifted(front, 0.15)
    t = np.arange(0.0, duration_s, 1.0 / PLANT_RATE_HZ)
    out = switched_plant([(0.0, plant), (at_s, plant.element_changed(element, *factors))], front, rear, t)
    return write_ride(path, plant, out, t, front, rear, rates, seed, label=label)
