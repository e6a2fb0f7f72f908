"""Physical effects the paper's linear model lacks, as model data (the ``effects:`` list of a model YAML).

Each effect is a frozen dataclass with physical parameters (SI units). Three families:

* **input transformations** - :class:`WheelbaseDelay` (rear road = front road ``delay_s`` earlier,
  ``delay_s = wheelbase_m / v`` when a speed is known) and :class:`SensorTimeOffset` (a stream's stamps
  are ``offset_s`` later than the true time);
* **linear parameter changes** - :class:`RiderMassScale` (rider segment masses times ``scale``);
* **forces** - on an element, state dependent: :class:`AsymmetricDamping`, :class:`ProgressiveStiffness`,
  :class:`CoulombFriction`; or at a node, exogenous: :class:`EngineHarmonic`.

Element sign convention: an element listed ``between: [lower, upper]`` (a road input is always the
lower end) has elongation ``e = z_upper - z_lower`` measured from static equilibrium, and is in
compression when ``de/dt < 0``. Its tension ``F(e, de/dt)`` pulls the upper node down and the lower
node up; the linear element carries ``k e + c de/dt`` and an effect adds the rest, so the linear part
stays exact in the integrators (:mod:`moto_vib_ros.nonlinear`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import MISSING, asdict, dataclass, fields
from typing import Any, ClassVar

import numpy as np


class EffectConfigError(ValueError):
    """An effect description that cannot be used, naming the field at fault."""


@dataclass(frozen=True)
class Effect:
    """Base class: ``name`` is the YAML ``effect:`` key."""

    name: ClassVar[str] = ""

    def parameters(self) -> dict[str, Any]:
        return {k: v for k, v in asdict(self).items() if v is not None}

    def to_dict(self) -> dict[str, Any]:
        return {"effect": self.name, **self.parameters()}


@dataclass(frozen=True)
class WheelbaseDelay(Effect):
    """The rear tyre meets the front profile ``delay_s`` later (``wheelbase_m / speed``)."""

    name: ClassVar[str] = "wheelbase_delay"
    delay_s: float
    wheelbase_m: float | None = None

    def delay_at(self, speed_m_s: float | None) -> float:
        """The delay [s]: ``wheelbase_m / speed`` when both are known and the speed is > 0.5 m/s."""
        if self.wheelbase_m is not None and speed_m_s is not None and speed_m_s > 0.5:
            return self.wheelbase_m / speed_m_s
        return self.delay_s


@dataclass(frozen=True)
class SensorTimeOffset(Effect):
    """``topic``'s stamps are ``offset_s`` later than the true sample time (true = stamp - offset)."""

    name: ClassVar[str] = "sensor_time_offset"
    topic: str
    offset_s: float


@dataclass(frozen=True)
class RiderMassScale(Effect):
    """Every rider segment's mass times ``scale`` (a heavier or lighter rider, same build)."""

    name: ClassVar[str] = "rider_mass_scale"
    scale: float


@dataclass(frozen=True)
class AsymmetricDamping(Effect):
    """Damping ``c_compression`` when ``de/dt < 0``, ``c_rebound`` when ``de/dt > 0`` [N s/m]."""

    name: ClassVar[str] = "asymmetric_damping"
    element: str
    c_compression: float
    c_rebound: float


@dataclass(frozen=True)
class ProgressiveStiffness(Effect):
    """Spring force ``k e (1 + (e / d0_m)^2)``: stiffening with deflection (bump rubbers, foam)."""

    name: ClassVar[str] = "progressive_stiffness"
    element: str
    d0_m: float


@dataclass(frozen=True)
class CoulombFriction(Effect):
    """Dry friction ``force_n sign(de/dt)`` in parallel with the element (fork bushings, seals)."""

    name: ClassVar[str] = "coulomb_friction"
    element: str
    force_n: float


@dataclass(frozen=True)
class EngineHarmonic(Effect):
    """An exogenous force ``force_n sin(2 pi freq_hz t + phase_rad)`` at ``node``.

    ``t`` is the stamp time in seconds (since the epoch), so ``freq_hz`` must keep its full precision.
    """

    name: ClassVar[str] = "engine_harmonic"
    node: str
    freq_hz: float
    force_n: float
    phase_rad: float = 0.0

    def force(self, t: np.ndarray | float) -> np.ndarray | float:
        return self.force_n * np.sin(2 * math.pi * self.freq_hz * np.asarray(t) + self.phase_rad)


EFFECT_TYPES: dict[str, type[Effect]] = {
    cls.name: cls
    for cls in (WheelbaseDelay, SensorTimeOffset, RiderMassScale, AsymmetricDamping, ProgressiveStiffness,
                CoulombFriction, EngineHarmonic)
}
ELEMENT_EFFECTS = (AsymmetricDamping, ProgressiveStiffness, CoulombFriction)

# (field, check, expectation) per numeric field; the element/node/topic fields are checked by name.
_CHECKS: dict[str, tuple[str, str]] = {
    "delay_s": ("nonneg", "a delay >= 0 s"),
    "wheelbase_m": ("positive", "a wheelbase > 0 m"),
    "offset_s": ("finite", "an offset in s"),
    "scale": ("positive", "a mass scale > 0"),
    "c_compression": ("nonneg", "a damping >= 0 N s/m"),
    "c_rebound": ("nonneg", "a damping >= 0 N s/m"),
    "d0_m": ("positive", "a reference deflection > 0 m"),
    "force_n": ("nonneg", "a force amplitude >= 0 N"),
    "freq_hz": ("positive", "a frequency > 0 Hz"),
    "phase_rad": ("finite", "a phase in rad"),
}


def effect_from_dict(data: Mapping[str, Any], where: str, source: str, *, elements: Sequence[str],
                     nodes: Sequence[str]) -> Effect:
    """One ``effects[i]`` mapping -> :class:`Effect`, validated against the model's names."""
    def fail(field: str, got: Any, expected: str) -> EffectConfigError:
        return EffectConfigError(f"{source}: field '{where}.{field}': got {got!r}, expected {expected}")

    if not isinstance(data, Mapping):
        raise EffectConfigError(f"{source}: field '{where}': got {data!r}, expected a mapping with 'effect'")
    kind = data.get("effect")
    cls = EFFECT_TYPES.get(kind)  # type: ignore[arg-type]
    if cls is None:
        raise fail("effect", kind, f"one of {', '.join(EFFECT_TYPES)}")
    allowed = {f.name for f in fields(cls)}
    extra = sorted(set(data) - allowed - {"effect"})
    if extra:
        raise fail(extra[0], data[extra[0]], f"only the fields {', '.join(sorted(allowed))} for {kind}")
    values: dict[str, Any] = {}
    for f in fields(cls):
        if f.name not in data:
            if f.default is not MISSING:
                continue
            raise EffectConfigError(f"{source}: field '{where}.{f.name}' is missing (needed by {kind})")
        v = data[f.name]
        if f.name == "element":
            if v not in elements:
                raise fail(f.name, v, f"one of the elements ({', '.join(elements)})")
        elif f.name == "node":
            if v not in nodes:
                raise fail(f.name, v, f"one of the nodes ({', '.join(nodes)})")
        elif f.name == "topic":
            if not isinstance(v, str) or not v.startswith("/"):
                raise fail(f.name, v, "a topic name starting with '/'")
        else:
            check, expected = _CHECKS[f.name]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
                raise fail(f.name, v, expected)
            v = float(v)
            if (check == "positive" and v <= 0) or (check == "nonneg" and v < 0):
                raise fail(f.name, v, expected)
        values[f.name] = v
    return cls(**values)


def effects_from_list(raw: Any, source: str, *, elements: Sequence[str], nodes: Sequence[str]
                      ) -> tuple[Effect, ...]:
    if raw is None:
        return ()
    if not isinstance(raw, Sequence) or isinstance(raw, str):
        raise EffectConfigError(f"{source}: field 'effects': got {raw!r}, expected a list of {{effect: ...}}")
    out = tuple(effect_from_dict(r, f"effects[{i}]", source, elements=elements, nodes=nodes)
                for i, r in enumerate(raw))
    for once in (WheelbaseDelay, RiderMassScale):
        if sum(isinstance(e, once) for e in out) > 1:
            raise EffectConfigError(f"{source}: field 'effects': more than one {once.name}; expected at most one")
    return out

