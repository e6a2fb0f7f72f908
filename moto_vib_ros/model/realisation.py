"""One realisation of "model + effects", used by every command; each stage written once.

* **linear** (:func:`linear_part`) - the netlist with the ``linear`` effects applied (rider mass
  scale): what :func:`~moto_vib_ros.model.assembly.assemble` builds ``M, C, K`` from, and what the
  integrators realise exactly.
* **input** (:class:`InputTransform`) - the ``input`` effects: stamp offsets per topic (true time =
  stamp - offset, and a clock's drift), sensor gains (true value = reading / gain), sensor low-pass filters (a compared
  stream's prediction passes through its filter; a driving stream's filter is divided out of what it
  drives) and the rear road as the front one delayed by the wheelbase. Offline analysis and the live
  pipeline both ask this one object.
* **element** (:class:`ElementLaw`) - the ``element`` effects of one element combined into the extra
  tension ``g(e, de/dt)`` that :mod:`moto_vib_ros.dynamics.nonlinear` feeds back.
* **source** - exogenous node forces (:meth:`Effect.node_force <moto_vib_ros.model.effects.Effect.node_force>`).

Frequency-domain commands cannot carry a state-dependent tension: :func:`equivalent_linear` replaces
each ``element`` effect by its named equivalent linearisation (describing function) and says which,
so that a command's output states what it used; ``source`` effects are exogenous and do not change a
transfer function.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from moto_vib_ros.dsp.sensor_filter import SensorFilter
from moto_vib_ros.model.effects import Effect, Stage
from moto_vib_ros.model.netlist import Model


def linear_part(model: Model) -> Model:
    """The netlist the integrators realise exactly: the ``linear`` effects applied, no effects left (of one
    regime: a model whose effects change mid-ride is realised part by part, :mod:`~moto_vib_ros.model.regimes`)."""
    if model.timed:
        from moto_vib_ros.model.regimes import require_one_regime

        require_one_regime(model, "this realisation")
    lin = replace(model, effects=())
    for e in model.effects:
        if e.stage is Stage.LINEAR:
            lin = e.apply_linear(lin)
    return lin


@dataclass(frozen=True)
class Linearised:
    """A linear netlist standing for a model in the frequency domain, with what was linearised how."""

    model: Model
    notes: tuple[str, ...]


def equivalent_linear(model: Model) -> Linearised:
    """:func:`linear_part` with every ``element`` effect replaced by its equivalent linearisation; the notes
    also say which ``source`` effects a transfer function leaves out."""
    lin = linear_part(model)
    notes = []
    for e in model.effects:
        if e.stage in (Stage.ELEMENT, Stage.SOURCE):
            lin, note = e.linearise(lin)
            notes.append(note)
    return Linearised(lin, tuple(notes))


def equivalent_linear_model(model: Model) -> Model:
    """The netlist of :func:`equivalent_linear` (for callers that state the notes elsewhere)."""
    return equivalent_linear(model).model


def element_ends(model: Model, element: str) -> tuple[str, str]:
    """``(lower, upper)`` of an element: as listed, except that a road input is always the lower end."""
    el = model.element(element)
    return (el.b, el.a) if el.b in model.input_names else (el.a, el.b)


def effects_of(model: Model, stage: Stage) -> tuple[Effect, ...]:
    return tuple(e for e in model.effects if e.stage is stage)


class InputTransform:
    """The ``input`` stage: what the model's input effects do to the measured streams.

    Offline and live code ask the same questions: :meth:`stamp_offset` (subtract from a topic's stamps
    to get the true sample time) and :meth:`rear_delay` (the rear road is the front one this much
    earlier; None when the model sets no delay, i.e. rear = front at the same instant, as the paper).
    """

    def __init__(self, model: Model) -> None:
        self.effects = effects_of(model, Stage.INPUT)
        self._offsets: dict[str, float] = {}
        self._delays = tuple(e for e in self.effects if e.rear_delay_s(None) is not None)  # asked per sample live

    def stamp_offset(self, topic: str) -> float:
        off = self._offsets.get(topic)
        if off is None:
            off = self._offsets[topic] = float(sum(e.stamp_offset_s(topic) for e in self.effects))
        return off

    def offsets(self, topics: list[str] | tuple[str, ...]) -> dict[str, float]:
        """``{topic: offset_s}`` of the topics with a non-zero offset."""
        return {t: self.stamp_offset(t) for t in topics if self.stamp_offset(t) != 0.0}

    def drift(self, topic: str) -> tuple[float, float] | None:
        """``(rate, since_s)``: ``topic``'s stamps gain ``rate`` [s/s] on the true time from stamp ``since_s``,
        beyond :meth:`stamp_offset` (the clock-rate effects combined); None for a clock of the right rate."""
        parts = [d for d in (e.stamp_drift(topic) for e in self.effects) if d is not None]
        rate = sum(r for r, _ in parts)
        if not parts or rate == 0.0:
            return None
        return rate, sum(r * s for r, s in parts) / rate

    def drifts(self, topics: list[str] | tuple[str, ...]) -> dict[str, tuple[float, float]]:
        """``{topic: (rate, since_s)}`` of the topics whose clock drifts."""
        return {t: d for t in topics if (d := self.drift(t)) is not None}

    def stamps_of(self, topic: str, true_t: np.ndarray) -> np.ndarray:
        """The stamps ``topic``'s sensor gives the samples taken at the true times ``true_t`` [s]."""
        d = self.drift(topic)
        st = np.asarray(true_t, float) + self.stamp_offset(topic)
        return st if d is None else st + d[0] * (np.asarray(true_t, float) - d[1])

    def true_times(self, topic: str, stamps: np.ndarray) -> np.ndarray:
        """True sample times [s] of ``topic``'s stamps (a new array)."""
        t = np.asarray(stamps, float) - self.stamp_offset(topic)
        d = self.drift(topic)
        return t if d is None else (t + d[0] * d[1]) / (1.0 + d[0])

    def clock_key(self, topics: list[str] | tuple[str, ...]) -> tuple:
        """What the measured streams depend on, hashable: every stamp offset, drift and gain."""
        return (tuple(sorted(self.offsets(topics).items())), tuple(sorted(self.drifts(topics).items())),
                tuple(sorted(self.gains(topics).items())))

    def gain(self, topic: str) -> float:
        """What ``topic``'s sensor reads per unit of the true value (the product of its gain effects)."""
        return float(math.prod(e.stream_gain(topic) for e in self.effects))

    def gains(self, topics: list[str] | tuple[str, ...]) -> dict[str, float]:
        """``{topic: gain}`` of the topics whose sensor gain is not 1."""
        return {t: self.gain(t) for t in topics if self.gain(t) != 1.0}

    def true_values(self, topic: str, values: np.ndarray) -> np.ndarray:
        """``topic``'s readings as true values (``values`` itself when its sensor is true)."""
        g = self.gain(topic)
        return values if g == 1.0 else np.asarray(values, float) / g

    def filters(self, topic: str) -> tuple[SensorFilter, ...]:
        """The low-pass filters ``topic``'s sensor reads through (none for an unfiltered sensor)."""
        return tuple(f for f in (e.stream_filter(topic) for e in self.effects) if f is not None)

    def filtered(self, topics: list[str] | tuple[str, ...]) -> dict[str, tuple[SensorFilter, ...]]:
        """``{topic: filters}`` of the topics whose sensor filters."""
        return {t: self.filters(t) for t in topics if self.filters(t)}

    def filter_response(self, topic: str, freq_hz: np.ndarray) -> np.ndarray:
        """The complex response of ``topic``'s sensor filters at ``freq_hz`` [Hz] (1 without any)."""
        h = np.ones(np.asarray(freq_hz).shape, dtype=complex)
        for f in self.filters(topic):
            h = h * f.response(freq_hz)
        return h

    def as_compared(self, x: np.ndarray, fs: float, compared: str, driving: tuple[str, ...]) -> np.ndarray:
        """A prediction ``x`` on a grid of ``fs`` [Hz], from rest, as the sensor of ``compared`` would read it
        when the model is driven by ``driving``: through the compared sensor's filters, and with the driving
        sensors' filters divided out (the model is linear in its drive; exact in the analysis band). ``x``
        itself when no filter acts."""
        mine = self.filters(compared)
        theirs = [self.filters(t) for t in driving]
        if any(th != theirs[0] for th in theirs[1:]):
            raise ValueError(f"the driving sensors {', '.join(driving)} filter differently; expected one filter "
                             "on all of them, as one front and rear road sensor")
        for f in mine:
            x = f.apply(x, fs)
        for f in theirs[0] if theirs else ():
            x = f.undo(x, fs)
        return x

    @property
    def delays_rear(self) -> bool:
        return bool(self._delays)

    def rear_delay(self, speed_m_s: float | None) -> float | None:
        """The rear road's delay behind the front [s] at ``speed_m_s``; None without a delaying effect."""
        if not self._delays:
            return None
        return sum(e.rear_delay_s(speed_m_s) or 0.0 for e in self._delays)

    def rear_wheelbase(self) -> float | None:
        """The wheelbase [m] the rear road follows the front by, in travelled distance (see
        :mod:`~moto_vib_ros.model.rear_wheel`); None when a delaying effect states a time delay only."""
        wbs = [getattr(e, "wheelbase_m", None) for e in self._delays]
        return sum(wbs) if wbs and all(w is not None for w in wbs) else None  # type: ignore[arg-type]

    def rear_delay_function(self) -> Callable[[float | None], float | None]:
        """:meth:`rear_delay` as one callable, for a per-sample caller (the effect's own method when one
        effect sets the delay)."""
        return self._delays[0].rear_delay_s if len(self._delays) == 1 else self.rear_delay

    def rear_from_front(self, t: np.ndarray, front: np.ndarray, speed_m_s: float | None = None) -> np.ndarray:
        """The rear road on the grid ``t`` [s]: the front ``rear_delay`` earlier (the first value before the
        recording), or the front itself without a delay."""
        tau = self.rear_delay(speed_m_s)
        if not tau:
            return np.asarray(front, float).copy()
        return np.interp(np.asarray(t) - tau, t, front)

    def input_weights(self, freq_hz: np.ndarray, n_inputs: int, speed_m_s: float | None = None) -> np.ndarray:
        """Frequency-domain form: ``(N, n_inputs)`` weights ``[1, exp(-j w tau)]`` of the road inputs."""
        w = np.ones((np.asarray(freq_hz).size, n_inputs), dtype=complex)
        tau = self.rear_delay(speed_m_s)
        if tau and n_inputs >= 2:
            w[:, 1] = np.exp(-2j * math.pi * np.asarray(freq_hz) * tau)
        return w


LAW_TERMS = ("c_neg", "c_pos", "k3", "f", "vs")  # the element laws' common form, as the compiled loop reads it


@dataclass
class ElementLaw:
    """The ``element`` stage for one element: its effects combined into one extra tension."""

    element: str
    stiffness: float
    damping: float
    min_mass: float
    effects: tuple[Effect, ...]

    def stable_step(self) -> float:
        """Longest sub-step [s] for which every effect's extra force, held over it, stays stable."""
        return min((e.stable_step_s(self.stiffness, self.damping, self.min_mass) for e in self.effects),
                   default=math.inf)

    def at_step(self, h: float) -> Callable[[float, float], float]:
        """``tension(e, v)`` for a fixed sub-step ``h``, as one closure (built once per step length)."""
        k, c, m = self.stiffness, self.damping, self.min_mass
        parts = [e.element_law(k, c, m, h) for e in self.effects]  # built once a sample: one call each
        if len(parts) == 1 and parts[0] is not None:
            return parts[0]
        laws = [law for law in parts if law is not None]
        return lambda e, v: sum(law(e, v) for law in laws)

    def terms_at_step(self, h: float) -> np.ndarray | None:
        """:meth:`at_step` as the row ``[c_neg, c_pos, k3, f, vs]`` of ``g = (c_neg if v < 0 else c_pos) v +
        k3 e^3 + f tanh(v / vs)`` (the compiled integrator's form); None when an effect's law has another form
        or two frictions share the element."""
        row = dict.fromkeys(LAW_TERMS, 0.0)
        row["vs"] = 1.0
        for e in self.effects:
            terms = e.law_terms(self.stiffness, self.damping, self.min_mass, h)
            if terms is None or ("f" in terms and row["f"] != 0.0):
                return None
            for k, v in terms.items():
                row[k] = v if k in ("f", "vs") else row[k] + v
        return np.array([row[k] for k in LAW_TERMS])


def element_laws(model: Model, keep: Callable[[str, str], bool] = lambda lower, upper: True) -> list[ElementLaw]:
    """One :class:`ElementLaw` per element carrying ``element`` effects (in order of first mention);
    ``keep(lower, upper)`` selects elements by their ends."""
    base = linear_part(model)
    by_element: dict[str, list[Effect]] = {}
    for e in effects_of(model, Stage.ELEMENT):
        assert e.target is not None
        by_element.setdefault(e.target, []).append(e)
    laws = []
    for name, effs in by_element.items():
        lower, upper = element_ends(base, name)
        if not keep(lower, upper):
            continue
        el = base.element(name)
        masses = [base.masses[base.node_index(x)] for x in (lower, upper) if x in base.node_names]
        laws.append(ElementLaw(name, el.stiffness, el.damping, min(masses), tuple(effs)))
    return laws
