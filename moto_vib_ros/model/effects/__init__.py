"""Physical effects the paper's linear model lacks, as model data (the ``effects:`` list of a model YAML).

One class per module; adding an effect is its module and one line of :data:`EFFECT_TYPES`, and its kind in
the diagnosis (:mod:`moto_vib_ros.analysis.diagnose.kinds`: how it is fitted and judged). Every
effect says which stage of the realisation it acts in (:class:`~.base.Stage`) and overrides that
stage's hook (:mod:`moto_vib_ros.model.realisation` applies them).

Element sign convention: an element listed ``between: [lower, upper]`` (a road input is always the
lower end) has elongation ``e = z_upper - z_lower`` measured from static equilibrium, and is in
compression when ``de/dt < 0``. Its tension ``F(e, de/dt)`` pulls the upper node down and the lower
node up; the linear element carries ``k e + c de/dt`` and an effect adds the rest, so the linear part
stays exact in the integrators (:mod:`moto_vib_ros.dynamics.nonlinear`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from moto_vib_ros.model.effects.asymmetric_damping import AsymmetricDamping
from moto_vib_ros.model.effects.attached_mass import AttachedMass
from moto_vib_ros.model.effects.base import (
    Effect,
    EffectConfigError,
    ElementEffect,
    ModelNames,
    Parameter,
    Stage,
)
from moto_vib_ros.model.effects.coulomb_friction import CoulombFriction
from moto_vib_ros.model.effects.element_change import ElementChange
from moto_vib_ros.model.effects.engine_harmonic import EngineHarmonic
from moto_vib_ros.model.effects.mass_change import MassChange
from moto_vib_ros.model.effects.missing_element import MissingElement
from moto_vib_ros.model.effects.progressive_stiffness import ProgressiveStiffness
from moto_vib_ros.model.effects.rider_mass_scale import RiderMassScale
from moto_vib_ros.model.effects.sensor_clock_rate import SensorClockRate
from moto_vib_ros.model.effects.sensor_gain import SensorGain
from moto_vib_ros.model.effects.sensor_lowpass import SensorLowpass
from moto_vib_ros.model.effects.sensor_time_offset import SensorTimeOffset
from moto_vib_ros.model.effects.wheelbase_delay import WheelbaseDelay

# The registry, in the order equally good explanations are preferred (the more common physical cause first).
# A sensor's gain, one parameter on one stream, comes before physics spread over the body; linear changes
# of the netlist come before the nonlinear laws that could mimic them (fewer assumptions). A sensor's low-pass
# comes after its clock offset: above the band both are a delay, and the offset has no magnitude to claim; a
# clock that drifts comes after a constant offset (one parameter fewer).
EFFECT_TYPES: dict[str, type[Effect]] = {cls.name: cls for cls in (
    WheelbaseDelay,
    SensorGain,
    RiderMassScale,
    ElementChange,
    MassChange,
    MissingElement,
    AttachedMass,
    AsymmetricDamping,
    ProgressiveStiffness,
    CoulombFriction,
    EngineHarmonic,
    SensorTimeOffset,
    SensorLowpass,
    SensorClockRate,
)}

__all__ = ["EFFECT_TYPES", "AsymmetricDamping", "AttachedMass", "CoulombFriction", "Effect", "EffectConfigError",
           "ElementChange", "ElementEffect", "EngineHarmonic", "MassChange", "MissingElement", "ModelNames",
           "Parameter", "ProgressiveStiffness", "RiderMassScale", "SensorClockRate", "SensorGain", "SensorLowpass",
           "SensorTimeOffset",
           "Stage",
           "WheelbaseDelay",
           "check_once", "effect_from_dict", "repeated_once"]


def effect_from_dict(data: Any, where: str, source: str, names: ModelNames) -> Effect:
    """One ``effects[i]`` mapping -> :class:`Effect`, validated against the model's names."""
    from moto_vib_ros.model.keys import did_you_mean, short

    if not isinstance(data, Mapping):
        from moto_vib_ros.model.keys import short

        raise EffectConfigError(f"{source}: field '{where}': got {short(data)}, expected a mapping with 'effect'")
    kind = data.get("effect")
    cls = EFFECT_TYPES.get(kind) if isinstance(kind, str) else None
    if cls is None:
        hint = did_you_mean(kind, list(EFFECT_TYPES)) if isinstance(kind, str) else ""
        raise EffectConfigError(f"{source}: field '{where}.effect': got {short(kind)}{hint}, expected one of "
                                f"{', '.join(EFFECT_TYPES)}")
    return cls.from_dict(data, where, source, names)


def repeated_once(effects: Sequence[Effect]) -> str | None:
    """The first kind that allows one effect (:attr:`Effect.ONCE`) held more than once, or None."""
    return next((cls.name for cls in EFFECT_TYPES.values() if cls.ONCE and sum(type(e) is cls for e in effects) > 1),
                None)


def check_once(effects: Sequence[Effect], source: str) -> None:
    """At most one effect of each kind that allows one (:attr:`Effect.ONCE`)."""
    if (kind := repeated_once(effects)) is not None:
        raise EffectConfigError(f"{source}: field 'effects': more than one {kind}; expected at most one")
