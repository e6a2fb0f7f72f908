"""What every effect is: physical parameters with units, bounds and null values, YAML (de)serialisation,
and the stage of the realisation it acts in. How the diagnosis fits and judges an effect is its own
(:mod:`moto_vib_ros.analysis.diagnose.kinds`): this layer knows the physics only.

An effect subclass declares its parameters in ``PARAMETERS`` and overrides the hook of its stage; the
other hooks keep their neutral defaults, so no code outside an effect's module asks which effect it is.

Stages (:class:`Stage`), each realised once, in :mod:`moto_vib_ros.model.realisation`:

* ``linear`` - changes the netlist (``M``, ``C``, ``K``): :meth:`Effect.apply_linear`;
* ``input`` - transforms the measured streams (stamps, values, the rear road): :meth:`Effect.stamp_offset_s`,
  :meth:`Effect.stamp_drift`, :meth:`Effect.stream_gain`, :meth:`Effect.stream_filter`, :meth:`Effect.rear_delay_s`;
* ``element`` - a state-dependent extra tension of one element: :meth:`Effect.element_law`, with
  :meth:`Effect.linearise` for frequency-domain use (a named equivalent linearisation);
* ``source`` - an exogenous force at a node: :meth:`Effect.node_force`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import MISSING, asdict, dataclass, fields
from enum import Enum
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from moto_vib_ros.errors import MotoVibError

if TYPE_CHECKING:
    from moto_vib_ros.dsp.sensor_filter import SensorFilter
    from moto_vib_ros.model.netlist import Model


class EffectConfigError(MotoVibError):
    """An effect description that cannot be used, naming the field at fault."""


class Stage(str, Enum):
    """Where an effect acts in the realisation of a model."""

    LINEAR = "linear"
    INPUT = "input"
    ELEMENT = "element"
    SOURCE = "source"


@dataclass(frozen=True)
class Parameter:
    """A numeric effect parameter: unit, physical bounds, the value at which the effect vanishes.

    ``description`` says what is expected in words (e.g. ``a delay >= 0 s``); ``low``/``high`` bound what a
    model file may hold (they keep the model well-conditioned) and what a fitter searches; ``open_low``
    excludes ``low`` itself. ``free``: False for a parameter set by others (a wheelbase derived from the
    delay and the speed, the stamp a clock's offset refers to).
    """

    unit: str
    low: float
    high: float
    description: str
    null: float | None = None
    open_low: bool = False
    free: bool = True
    circular: bool = False  # a phase [rad] of a sinusoid in stamp time (2 pi periodic)

    def check(self, value: Any) -> float | None:
        """The value as float, or None when it is not a finite number inside the bounds."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return None
        x = float(value)
        if not math.isfinite(x) or x > self.high or x < self.low or (self.open_low and x == self.low):
            return None
        return x

    def expected(self) -> str:
        return f"{self.description} (from {self.low:g} to {self.high:g} {self.unit})"


@dataclass(frozen=True)
class ModelNames:
    """The names an effect's target may refer to."""

    nodes: Sequence[str]
    elements: Sequence[str]
    inputs: Sequence[str] = ()
    joined: Sequence[tuple[str, str]] = ()  # the ends of every element (what a new element must not join)


TARGETS = {"element": "elements", "node": "nodes"}


@dataclass(frozen=True)
class Effect:
    """Base class of the physical effects a linear netlist lacks (see the module docstring)."""

    name: ClassVar[str] = ""
    stage: ClassVar[Stage] = Stage.LINEAR
    PARAMETERS: ClassVar[Mapping[str, Parameter]] = {}
    ONCE: ClassVar[bool] = False  # at most one per model (a second would be the same thing twice)
    OWN_FIELDS: ClassVar[tuple[str, ...]] = ()  # fields the subclass's from_dict validates itself
    OPTIONAL_PARTS: ClassVar[bool] = False  # parameters may be left out (None), at least one set

    # -- data ------------------------------------------------------------------------------------
    def parameters(self) -> dict[str, Any]:
        """Every field that is set, targets included (the YAML mapping without ``effect``)."""
        return {k: v for k, v in asdict(self).items() if v is not None}

    def to_dict(self) -> dict[str, Any]:
        return {"effect": self.name, **self.parameters()}

    @property
    def target(self) -> str | None:
        """The element, node or topic the effect acts on (None for a model-wide effect)."""
        return None

    @property
    def label(self) -> str:
        return self.name if self.target is None else f"{self.name}:{self.target}"

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str, source: str, names: ModelNames) -> Effect:
        """One validated effect from its YAML mapping (``effect:`` already chosen this class)."""
        def fail(key: str, got: Any, expected: str) -> EffectConfigError:
            from moto_vib_ros.model.keys import short

            return EffectConfigError(f"{source}: field '{where}.{key}': got {short(got)}, expected {expected}")

        allowed = {f.name for f in fields(cls)}
        for key in data:
            if key != "effect" and key not in allowed:
                from moto_vib_ros.model.keys import did_you_mean

                raise EffectConfigError(f"{source}: field '{where}.{key}': unknown key for {cls.name}"
                                        f"{did_you_mean(key, sorted(allowed))}; expected only "
                                        f"{', '.join(sorted(allowed))}")
        values: dict[str, Any] = {}
        for f in fields(cls):
            if f.name not in data:
                if f.default is MISSING:
                    raise EffectConfigError(f"{source}: field '{where}.{f.name}' is missing (needed by {cls.name})")
                continue
            v = data[f.name]
            if f.name in cls.OWN_FIELDS:
                pass
            elif f.name in TARGETS:
                options = getattr(names, TARGETS[f.name])
                if v not in options:
                    raise fail(f.name, v, f"one of the {TARGETS[f.name]} ({', '.join(options)})")
            elif f.name == "topic":
                if not isinstance(v, str) or not v.startswith("/"):
                    raise fail(f.name, v, "a topic name starting with '/'")
            else:
                p = cls.PARAMETERS[f.name]
                x = p.check(v)
                if x is None:
                    raise fail(f.name, v, p.expected())
                v = x
            values[f.name] = v
        if cls.OPTIONAL_PARTS and all(values.get(k) is None for k in cls.PARAMETERS):
            raise EffectConfigError(f"{source}: field '{where}': {cls.name} sets neither "
                                    f"{' nor '.join(cls.PARAMETERS)}; expected at least one")
        return cls(**values)

    def free_parameters(self) -> tuple[str, ...]:
        """The parameters that are the effect's own (:attr:`Parameter.free`) and set (an optional part left
        out is not)."""
        return tuple(k for k, p in self.PARAMETERS.items() if p.free and getattr(self, k, None) is not None)

    # -- stage hooks (neutral defaults) ----------------------------------------------------------
    def apply_linear(self, model: Model) -> Model:
        """The netlist with this effect's change of ``M``, ``C``, ``K`` (``linear`` stage)."""
        return model

    def stamp_offset_s(self, topic: str) -> float:
        """How much later than the true sample time ``topic``'s stamps are [s] (``input`` stage)."""
        return 0.0

    def stamp_drift(self, topic: str) -> tuple[float, float] | None:
        """``(rate, since_s)``: ``topic``'s stamps gain ``rate`` [s/s] on the true time from stamp ``since_s``
        beyond :meth:`stamp_offset_s` (``input`` stage; None for a clock of the right rate)."""
        return None

    def stream_gain(self, topic: str) -> float:
        """What ``topic``'s sensor reads per unit of the true value (``input`` stage; 1 for a true sensor)."""
        return 1.0

    def stream_filter(self, topic: str) -> SensorFilter | None:
        """The low-pass ``topic``'s sensor reads the true value through (``input`` stage; None: unfiltered)."""
        return None

    def rear_delay_s(self, speed_m_s: float | None) -> float | None:
        """The delay of the rear road behind the front [s], or None when this effect sets none."""
        return None

    def element_law(self, stiffness: float, damping: float, min_mass: float, h: float
                    ) -> Callable[[float, float], float] | None:
        """``g(e, de/dt)``: the extra tension [N] beyond the element's ``k e + c de/dt``, for sub-steps of
        length ``h`` [s] (``element`` stage); ``min_mass`` is the lighter end's mass [kg]."""
        return None

    def law_terms(self, stiffness: float, damping: float, min_mass: float, h: float) -> dict[str, float] | None:
        """:meth:`element_law` as data for the compiled integrator, the coefficients of
        ``g = (c_neg if v < 0 else c_pos) v + k3 e^3 + f tanh(v / vs)`` it sets; None when its law has another
        form (the Python loop then integrates it)."""
        return None

    def stable_step_s(self, stiffness: float, damping: float, min_mass: float) -> float:
        """Longest sub-step [s] for which the extra tension, held over it, stays stable and accurate."""
        return math.inf

    def linearise(self, model: Model) -> tuple[Model, str]:
        """``(netlist, note)``: the named equivalent linearisation a frequency response uses."""
        return model, ""

    def node_force(self, t: np.ndarray | float) -> np.ndarray | float:
        """The exogenous force [N] at :attr:`target` at stamp time ``t`` [s] (``source`` stage)."""
        return 0.0 * np.asarray(t, float)


@dataclass(frozen=True)
class ElementEffect(Effect):
    """An effect on one element (``element``): a state-dependent extra tension."""

    stage: ClassVar[Stage] = Stage.ELEMENT
    element: str

    @property
    def target(self) -> str:
        return self.element


# Amplitudes of the describing-function linearisations (harmonic balance at one reference motion).
REFERENCE_DEFLECTION_M = 5e-3
REFERENCE_VELOCITY_M_S = 0.1
