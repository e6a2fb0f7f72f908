"""The kinds of effect as the diagnosis sees them, one module per kind beside its physics in
:mod:`moto_vib_ros.model.effects`: fit scales, resolution and band limits, and where its candidates come
from. Adding an effect is its effect module and its kind module here, each one line in its registry.

:data:`KINDS` is in the order the candidate sources ask for them (:mod:`..sources`), within a family the
order their searches run (a clock's search starts from the offset's).
"""

from __future__ import annotations

from moto_vib_ros.analysis.diagnose.kinds import (
    asymmetric_damping,
    attached_mass,
    coulomb_friction,
    element_change,
    engine_harmonic,
    mass_change,
    missing_element,
    progressive_stiffness,
    rider_mass_scale,
    sensor_clock_rate,
    sensor_gain,
    sensor_lowpass,
    sensor_time_offset,
    wheelbase_delay,
)
from moto_vib_ros.analysis.diagnose.kinds.base import Hint, Kind, NullContrast
from moto_vib_ros.model.effects import Effect

__all__ = ["KINDS", "Hint", "Kind", "NullContrast", "kind_of", "kinds_in"]

KINDS: dict[str, Kind] = {m.KIND.name: m.KIND for m in (
    wheelbase_delay,
    sensor_time_offset,
    sensor_clock_rate,
    sensor_gain,
    sensor_lowpass,
    rider_mass_scale,
    engine_harmonic,
    asymmetric_damping,
    progressive_stiffness,
    coulomb_friction,
    element_change,
    missing_element,
    mass_change,
    attached_mass,
)}


def kind_of(effect: Effect) -> Kind:
    """The diagnosis's kind of ``effect``."""
    return KINDS[effect.name]


def kinds_in(family: str) -> list[Kind]:
    """The kinds a family's source asks for, in :data:`KINDS`' order."""
    return [k for k in KINDS.values() if k.family == family]
