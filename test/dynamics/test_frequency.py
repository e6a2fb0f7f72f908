"""Frequency responses against the paper's stated values and the independently reproduced table
(../shared/seed/NOTES.md), within 0.5 %."""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros.dynamics.frequency import (
    apparent_mass,
    driving_point_mechanical_impedance,
    goodness_of_fit,
    node_displacement_frf,
    peak,
    rider_responses,
    seat_to_head_transmissibility,
)
from moto_vib_ros.model import assemble

# (f [Hz], STH, AM [kg], DPMI [N s/m]) - NOTES.md table, computed independently twice.
NOTES_TABLE = [
    (0.5, 1.013, 61.43, 193.0),
    (1, 1.052, 63.61, 399.7),
    (2, 1.182, 70.80, 889.7),
    (3, 1.317, 77.61, 1462.9),
    (4, 1.371, 78.87, 1982.3),
    (5, 1.324, 73.79, 2318.2),
    (6, 1.226, 65.64, 2474.5),
    (8, 1.040, 49.96, 2511.4),
    (10, 0.933, 38.67, 2429.8),
    (15, 0.871, 22.15, 2087.4),
    (20, 0.739, 14.58, 1832.6),
]
REL = 0.005


@pytest.mark.parametrize(("f", "sth", "am", "dpmi"), NOTES_TABLE)
def test_notes_table(paper_model, f, sth, am, dpmi):
    r = rider_responses(paper_model, [f])
    assert abs(r.sth.magnitude[0]) == pytest.approx(sth, rel=REL)
    assert r.am.magnitude[0] == pytest.approx(am, rel=REL)
    assert r.dpmi.magnitude[0] == pytest.approx(dpmi, rel=REL)


def test_paper_text_values(paper_model):
    # Section 5.1: STH 1 at 0.1 Hz, 1.073 at 1.2 Hz, 1.110 at 1.5 Hz, 1.182 at 2 Hz, 1.323 at 5 Hz.
    f = [0.1, 1.2, 1.5, 2.0, 5.0]
    sth = seat_to_head_transmissibility(paper_model, f).magnitude
    np.testing.assert_allclose(sth, [1.000, 1.073, 1.110, 1.182, 1.323], rtol=REL)
    # Section 5.3: AM 60.7 kg at 0.1 Hz; section 5.2: DPMI 38.14 at 0.1 Hz, 2318.20 at 5 Hz, 1832.59 at 20 Hz.
    assert apparent_mass(paper_model, [0.1]).magnitude[0] == pytest.approx(60.70, rel=REL)
    dpmi = driving_point_mechanical_impedance(paper_model, [0.1, 1.0, 5.0, 20.0]).magnitude
    np.testing.assert_allclose(dpmi, [38.14, 400.0, 2318.20, 1832.59], rtol=REL)


def test_peaks(paper_model):
    f = np.linspace(0.1, 20, 4000)
    r = rider_responses(paper_model, f)
    f_sth, m_sth = peak(r.sth)
    assert m_sth == pytest.approx(1.371, rel=REL) and f_sth == pytest.approx(3.98, rel=REL)
    f_am, m_am = peak(r.am)
    assert m_am == pytest.approx(79.24, rel=REL) and f_am == pytest.approx(3.68, rel=REL)
    f_d, m_d = peak(r.dpmi)
    assert m_d == pytest.approx(2521.8, rel=REL) and f_d == pytest.approx(7.24, rel=REL)


def test_the_papers_peak_frequencies_are_points_on_flat_peaks(paper_model):
    """The paper prints the STH peak 1.37 "near 3.8 Hz" and the DPMI peak 2520.45 "at 7 Hz"; the model's
    values AT those frequencies are the paper's numbers (1.369 at 3.8 Hz, 2520.45 at 7.0 Hz), while its
    maxima, found here by bounded scalar maximisation (a second method, no grid), lie at 3.98 and
    7.24 Hz. The peaks are flat: within 0.5 % of the maximum over a band that holds the paper's
    frequencies, so the paper's frequencies are plateau points, not maxima (docs/paper_errata.md)."""
    from scipy.optimize import minimize_scalar

    def mag(q, f):
        return getattr(rider_responses(paper_model, [f]), q).magnitude[0]

    assert mag("sth", 3.8) == pytest.approx(1.37, rel=REL)
    assert mag("dpmi", 7.0) == pytest.approx(2520.45, rel=1e-4)
    for q, paper_f, model_f in (("sth", 3.8, 3.98), ("dpmi", 7.0, 7.24)):
        best = minimize_scalar(lambda f, q=q: -mag(q, f), bounds=(2.0, 10.0), method="bounded",
                               options={"xatol": 1e-6})
        assert best.x == pytest.approx(model_f, abs=0.01)
        assert abs(best.x - paper_f) / paper_f > 0.03  # the difference the docs state (4.7 %, 3.4 %)
        assert mag(q, paper_f) > (1 - REL) * -best.fun  # the paper's frequency is on the 0.5 % plateau


def test_erratum5_am_at_20hz_is_dpmi_over_omega(paper_model):
    """Section 5.3 says 30.7 kg at 20 Hz; the model's own DPMI gives 1832.59/(2 pi 20) = 14.58 kg."""
    am = apparent_mass(paper_model, [20.0]).magnitude[0]
    assert am == pytest.approx(1832.59 / (2 * np.pi * 20), rel=1e-3)
    assert am == pytest.approx(14.58, rel=REL)
    assert abs(am - 30.7) > 10


def test_sth_depends_only_on_rider_chain(paper_model):
    """Erratum 4: STH/AM are ratios to the seat motion, independent of motorcycle parameters."""
    f = np.geomspace(0.1, 20, 50)
    base = rider_responses(paper_model, f)
    stiff = paper_model.with_element("seat_cushion", stiffness=80000.0).with_element("tyre_rear", damping=100.0)
    other = rider_responses(stiff, f)
    np.testing.assert_allclose(other.sth.value, base.sth.value, rtol=1e-10)
    np.testing.assert_allclose(other.am.value, base.am.value, rtol=1e-10)
    # ... while the seat's own motion does change.
    z_base = node_displacement_frf(paper_model, f)[:, paper_model.node_index("seat")]
    z_other = node_displacement_frf(stiff, f)[:, stiff.node_index("seat")]
    assert np.max(np.abs(z_other / z_base - 1)) > 0.1


def test_printed_eq5_signs_give_no_resonance(paper_model):
    """Erratum 1: the printed diagonal m s^2 - c s - k (couplings +(c s + k)) has no resonance."""
    mats = assemble(paper_model)
    f = np.linspace(0.5, 20, 400)
    s = 1j * 2 * np.pi * f[:, None, None]
    printed = mats.M * s**2 - (mats.C * s + mats.K)  # flips every stiffness and damping sign
    z = np.linalg.solve(printed, (-(mats.Bk + mats.Bc * s)).sum(axis=2)[..., None])[..., 0]
    sth = np.abs(z[:, 8] / z[:, 4])
    assert np.all(np.diff(sth) < 0) or np.max(sth) < 1.01  # monotone: no STH peak at all
    corrected = rider_responses(paper_model, f).sth.magnitude
    assert corrected.max() > 1.3


def test_matrices_symmetric_and_positive(paper_model):
    mats = assemble(paper_model)
    for A in (mats.M, mats.C, mats.K):
        np.testing.assert_allclose(A, A.T)
        assert np.all(np.linalg.eigvalsh(A) > 0)
    # Static check: a unit road lift at both wheels lifts every node by exactly 1 m.
    z_static = np.linalg.solve(mats.K, mats.Bk @ np.ones(2))
    np.testing.assert_allclose(z_static, np.ones(9), rtol=1e-12)


def test_dpmi_phase_is_am_phase_plus_90(paper_model):
    f = np.geomspace(0.1, 20, 300)
    r = rider_responses(paper_model, f)
    np.testing.assert_allclose(r.dpmi.phase_deg - r.am.phase_deg, 90.0, atol=1e-9)
    assert r.sth.phase_deg[0] == pytest.approx(0.0, abs=0.1)
    assert r.sth.phase_deg[-1] < -120  # head lags the seat far past resonance


def test_vectorised_equals_per_frequency(paper_model):
    f = np.geomspace(0.1, 20, 2000)
    r = rider_responses(paper_model, f)
    idx = [0, 500, 1234, 1999]
    single = [rider_responses(paper_model, [f[i]]).sth.value[0] for i in idx]
    np.testing.assert_allclose(r.sth.value[idx], single, rtol=1e-12)


def test_goodness_of_fit_eq18():
    measured = np.array([1.0, 2.0, 3.0, 4.0])
    computed = np.array([1.1, 1.9, 3.2, 3.8])
    expected = 1 - np.sqrt((0.01 + 0.01 + 0.04 + 0.04) / 2) / 2.5
    assert goodness_of_fit(measured, computed) == pytest.approx(expected, rel=1e-12)
    assert goodness_of_fit(measured, measured) == 1.0
    with pytest.raises(ValueError, match="at least 3"):
        goodness_of_fit([1, 2], [1, 2])


def test_bad_grid(paper_model):
    with pytest.raises(ValueError, match="freq_hz"):
        rider_responses(paper_model, [0.0, 1.0])
