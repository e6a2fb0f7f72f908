"""Elasticities against central finite differences of the model; the optimisation lowers its metric
within its bounds."""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros.dsp.iso2631 import weighting_response
from moto_vib_ros.dynamics.frequency import rider_responses
from moto_vib_ros.dynamics.sensitivity import (
    RoadExcitation,
    elasticities,
    get_parameter,
    metric_and_gradient,
    optimise,
    set_parameter,
)

PARAMS = ["k:buttocks", "c:buttocks", "m:head", "m:lower_torso", "k:seat_cushion", "c:rear_suspension",
          "k:tyre_rear", "c:neck"]


def _fd(model, metric, name, ride=None, rel=1e-4):
    x = get_parameter(model, name)
    h = rel * x
    up = metric_and_gradient(set_parameter(model, name, x + h), metric, [], ride)[0]
    down = metric_and_gradient(set_parameter(model, name, x - h), metric, [], ride)[0]
    return (up - down) / (2 * h)


@pytest.mark.parametrize("metric", ["sth_peak", "am_peak", "seat_aw", "head_aw"])
def test_gradient_matches_finite_differences(paper_model, metric):
    ride = RoadExcitation("B", 40 / 3.6, 1.23)
    value, grad = metric_and_gradient(paper_model, metric, PARAMS, ride)
    for name, g in zip(PARAMS, grad, strict=True):
        fd = _fd(paper_model, metric, name, ride)
        x = get_parameter(paper_model, name)
        assert g * x / value == pytest.approx(fd * x / value, rel=1e-4, abs=1e-6), name


def test_resonance_frequency_sensitivity(paper_model):
    f_star, grad = metric_and_gradient(paper_model, "sth_peak_hz", PARAMS)
    assert f_star == pytest.approx(3.98, abs=0.01)
    for name, g in zip(PARAMS, grad, strict=True):
        x = get_parameter(paper_model, name)
        fd = _fd(paper_model, "sth_peak_hz", name, rel=1e-3)
        assert g * x / f_star == pytest.approx(fd * x / f_star, rel=0.01, abs=2e-3), name


def test_sth_is_insensitive_to_the_motorcycle(paper_model):
    """Erratum 4 in numbers: STH depends on the rider chain only."""
    rows = dict((n, e) for n, e, _ in elasticities(paper_model, "sth_peak"))
    for name in ("k:seat_cushion", "c:rear_suspension", "k:tyre_front", "m:chassis"):
        assert abs(rows[name]) < 1e-9
    assert abs(rows["k:buttocks"]) > 0.1


def test_weighted_rms_metric_by_independent_quadrature(paper_model):
    """head_aw from the spectra equals a direct sum over a linear grid of |Wk w^2 H|^2 G."""
    ride = RoadExcitation("C", 23.56 / 3.6, 0.0)
    value, _ = metric_and_gradient(paper_model, "head_aw", [], ride)
    f = np.linspace(0.5, 80, 20001)
    from moto_vib_ros.dynamics.frequency import node_displacement_frf

    z = node_displacement_frf(paper_model, f)[:, paper_model.node_index("head")]
    integrand = np.abs(weighting_response(f, "Wk")) ** 2 * (2 * np.pi * f) ** 4 * np.abs(z) ** 2 * ride.psd(f)
    direct = np.sqrt(np.sum(integrand) * (f[1] - f[0]))
    assert value == pytest.approx(direct, rel=2e-3)
    assert rider_responses(paper_model, [4.0]).sth.magnitude[0] > 1  # sanity: the model resonates near 4 Hz


def test_optimisation_lowers_metric_within_bounds(paper_model):
    params = ["k:seat_cushion", "c:seat_cushion"]
    bounds = [(12000.0, 30000.0), (900.0, 2500.0)]
    res = optimise(paper_model, "head_aw", params, bounds, RoadExcitation("C", 30 / 3.6, 1.23))
    assert res.after < res.before * 0.95
    for (name, (_, after)), (lo, hi) in zip(res.parameters.items(), bounds, strict=True):
        assert lo - 1e-9 <= after <= hi + 1e-9, name
    assert get_parameter(res.model, "k:seat_cushion") == pytest.approx(res.parameters["k:seat_cushion"][1])
    with pytest.raises(ValueError, match="outside"):
        optimise(paper_model, "head_aw", params, [(1.0, 2.0), (900.0, 2500.0)])
