"""The diagnosis's kinds of effect: one for every effect of the model layer, each with a source of candidates,
and fit spaces that rebuild the effect they start from."""

from __future__ import annotations

import math

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose import fit_space
from moto_vib_ros.analysis.diagnose.kinds import KINDS, kind_of
from moto_vib_ros.analysis.diagnose.settings import BAND_HZ
from moto_vib_ros.analysis.diagnose.sources import SOURCES
from moto_vib_ros.model.effects import (
    EFFECT_TYPES,
    AsymmetricDamping,
    AttachedMass,
    CoulombFriction,
    ElementChange,
    EngineHarmonic,
    MassChange,
    MissingElement,
    ProgressiveStiffness,
    RiderMassScale,
    SensorClockRate,
    SensorGain,
    SensorLowpass,
    SensorTimeOffset,
    WheelbaseDelay,
)

ONE_OF_EACH = (
    WheelbaseDelay(0.19, 1.23),
    SensorTimeOffset(T.IMU_HEAD, 0.009),
    SensorClockRate(T.IMU_HEAD, 0.004, 35.0, 1.75e9),
    SensorGain(T.IMU_SEAT, 1.08),
    SensorLowpass(T.IMU_HEAD, 30.0, 2, "butterworth"),
    RiderMassScale(1.12),
    EngineHarmonic("chassis", 47.3, 60.0, 1.1),
    AsymmetricDamping("suspension_rear", 300.0, 900.0),
    ProgressiveStiffness("buttocks", 0.02),
    CoulombFriction("suspension_front", 40.0, 3e-3),
    ElementChange("buttocks", 0.8, None),
    MissingElement(("chassis", "seat"), 2.0e4, None),
    MassChange("chassis", 1.3),
    AttachedMass("chassis", 12.0, 9.2, 0.06),
)


def test_every_effect_has_one_kind_and_every_kind_a_source_of_candidates():
    assert set(KINDS) == set(EFFECT_TYPES)
    assert {type(e).name for e in ONE_OF_EACH} == set(EFFECT_TYPES)
    families = {s.family for s in SOURCES}
    for kind in KINDS.values():
        assert kind.family in families, kind.name
        sources = [kind.propose is not None, kind.screen is not None, kind.proposed_by is not None]
        assert sum(sources) == 1, kind.name
        if kind.proposed_by is not None:
            assert KINDS[kind.proposed_by].propose is not None and KINDS[kind.proposed_by].family == kind.family
        if kind.screen is not None:
            assert kind.screens in ("element", "pair", "mass")
        assert set(kind.hints) <= set(kind.effect.PARAMETERS), kind.name


@pytest.mark.parametrize("effect", ONE_OF_EACH, ids=lambda e: e.name)
def test_a_fit_space_starts_at_its_effect_and_scales_its_variables_to_order_one(effect):
    t_ref = 1.75e9 + 30.0  # a fit's start in stamp time (a phase refers to stamp 0)
    fitted = fit_space.fitted_form(effect)
    z0, build = fit_space.to_fit_space(fitted, t_ref)
    back = build(z0)
    for k in fit_space.fitted_parameters(fitted):
        x, y = float(getattr(fitted, k)), float(getattr(back, k))
        if effect.PARAMETERS[k].circular:  # a phase in stamp time: to the rounding of 2 pi f t_ref (~5e11 rad)
            assert abs(math.remainder(x - y, 2 * math.pi)) < 4 * np.finfo(float).eps * 2 * math.pi * 47.3 * t_ref, k
        else:
            assert y == pytest.approx(x, rel=1e-12, abs=1e-15), k
    linear = [not effect.PARAMETERS[k].circular for k in fit_space.fitted_parameters(fitted)]
    assert np.all(np.abs(z0[linear]) < 50.0)  # a log, or a parameter over its own size (a phase: any turn)
    # and the effect as the model holds it again, derived parameters re-derived from the speed
    full = fit_space.with_fitted(effect, back, 6.545)
    assert full.free_parameters() == effect.free_parameters()


def test_a_derived_wheelbase_follows_the_fitted_delay_and_the_speed():
    wb = WheelbaseDelay(0.19, 1.23)
    assert fit_space.fitted_parameters(fit_space.fitted_form(wb)) == ("delay_s",)
    assert fit_space.with_fitted(wb, WheelbaseDelay(0.2), 6.0).wheelbase_m == pytest.approx(1.2)
    assert fit_space.derived_intervals(wb, {"delay_s": [0.19, 0.21]}, 6.0) == {"wheelbase_m": [1.14, 1.26]}


def test_a_log_parameter_is_fitted_as_its_logarithm():
    z0, build = fit_space.to_fit_space(SensorGain(T.IMU_SEAT, 1.08))
    assert z0[0] == pytest.approx(math.log(1.08), rel=1e-15)
    assert build(np.array([math.log(0.9)])).gain == pytest.approx(0.9, rel=1e-12)
    z0, _ = fit_space.to_fit_space(CoulombFriction("suspension_front", 2.0, 3e-3))
    assert z0[0] == pytest.approx(2.0 / 5.0)  # below its hinted scale, a force is scaled by 5 N


def test_a_body_resolved_only_with_its_resonance_in_the_band():
    outside = kind_of(AttachedMass("chassis", 1.0, 1.0, 0.1)).outside_band
    assert outside(AttachedMass("chassis", 12.0, 9.2, 0.06), BAND_HZ) is None
    assert "above" in outside(AttachedMass("chassis", 18.7, 26.5, 0.26), BAND_HZ)
    assert "below" in outside(AttachedMass("chassis", 12.0, 0.3, 0.1), BAND_HZ)


def test_a_stamp_offset_under_a_tenth_of_a_sample_is_below_resolution():
    below = kind_of(SensorTimeOffset(T.IMU_HEAD, 0.0)).below_resolution
    assert below(SensorTimeOffset(T.IMU_HEAD, 0.0004), {T.IMU_HEAD: 0.005})
    assert not below(SensorTimeOffset(T.IMU_HEAD, 0.0006), {T.IMU_HEAD: 0.005})


def test_an_engine_harmonics_normal_equations_equal_the_least_squares_of_its_columns():
    """The harmonic search's 2 x 2 normal equations against ``lstsq`` of the stacked matrix of 2 columns per
    sample (the second method), on three comparisons of a noisy sinusoid with a non-uniform stamp grid."""
    from moto_vib_ros.analysis.diagnose.kinds.engine_harmonic import _sinusoid_fit

    rng = np.random.default_rng(5)
    tau = np.cumsum(rng.uniform(0.0024, 0.0026, 9000))
    H = rng.normal(size=3) + 1j * rng.normal(size=3)
    a_true, f = 0.7 - 0.4j, 13.37
    resid = np.real(H[:, None] * a_true * np.exp(2j * np.pi * f * tau)) + 0.3 * rng.normal(size=(3, tau.size))
    w2 = rng.uniform(0.5, 2.0, 3)
    bb = float(w2 @ np.sum(resid**2, axis=1))
    for freq in (f, f + 0.013, 4.2):
        ph = np.exp(2j * np.pi * freq * tau)
        A = np.concatenate([np.column_stack([np.real(H[i] * ph), -np.imag(H[i] * ph)]) * np.sqrt(w2[i])
                            for i in range(3)])
        b = np.concatenate([resid[i] * np.sqrt(w2[i]) for i in range(3)])
        coef, *_ = np.linalg.lstsq(A, b, rcond=None)
        cost, a = _sinusoid_fit(H, freq, tau, resid, w2, bb)
        assert cost == pytest.approx(float(np.sum((b - A @ coef) ** 2)), rel=1e-10)
        assert a == pytest.approx(complex(coef[0], coef[1]), rel=1e-9, abs=1e-12)
    assert _sinusoid_fit(H, f, tau, resid, w2, bb)[1] == pytest.approx(a_true, abs=0.02)
