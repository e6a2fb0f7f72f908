"""Standard reference data: ISO 5982:2001 Annex C STH, ISO 2631-1 Annexes B and C, against the standards' text."""

from __future__ import annotations

import json

import pytest

from moto_vib_ros.analysis.reference import load_reference
from moto_vib_ros.analysis.standards import ISO5982_FILE, ISO5982_STH_CHECK, iso5982_sth, write_iso5982_reference
from moto_vib_ros.cli import main
from moto_vib_ros.dsp.iso2631 import comfort_reactions, health_guidance_zone
from moto_vib_ros.model import package_share

SHIPPED = package_share() / "config" / "references" / ISO5982_FILE


@pytest.mark.parametrize(("f", "magnitude"), ISO5982_STH_CHECK)
def test_iso5982_annex_c_check_values_to_their_three_decimals(f, magnitude):
    assert iso5982_sth([f]).magnitude[0] == pytest.approx(magnitude, abs=5e-4)


def test_the_shipped_reference_is_the_definition(tmp_path):
    again = write_iso5982_reference(tmp_path / ISO5982_FILE)
    assert again.read_text() == SHIPPED.read_text()
    ref = load_reference(SHIPPED)
    c = ref.curves["sth"]
    assert c.freq_hz[0] == pytest.approx(0.5) and c.freq_hz[-1] == pytest.approx(20.0)
    assert c.magnitude == pytest.approx(iso5982_sth(c.freq_hz).magnitude, rel=1e-5)  # 6 digits written
    assert any("ISO 5982:2001 Annex C" in line for line in ref.provenance)


def test_frf_and_validate_score_against_iso5982_by_default(tmp_path):
    assert main(["frf", "--out", str(tmp_path / "f"), "--points", "50"]) == 0
    s = json.loads((tmp_path / "f" / "summary.json").read_text())
    eps = s["sth"]["goodness_of_fit_eq18"]["iso5982_2001_annex_c_sth"]
    assert 0.85 < eps < 0.95  # the paper's rider peaks at 1.37 / 3.98 Hz, the standard's mean at 1.50 / 4.5 Hz
    assert main(["frf", "--out", str(tmp_path / "g"), "--points", "50", "--no-standard-reference"]) == 0
    assert "goodness_of_fit_eq18" not in json.loads((tmp_path / "g" / "summary.json").read_text())["sth"]
    bag = package_share() / "bags" / "rig_sine_sweep"
    assert main(["validate", str(bag), "--out", str(tmp_path / "v")]) == 0
    refs = json.loads((tmp_path / "v" / "validation.json").read_text())["quantities"]["sth"]["references"]
    iso = refs["iso5982_2001_annex_c_sth"]
    assert iso["eps_model_vs_reference"] == pytest.approx(eps, abs=0.02)
    assert iso["eps_measured_vs_reference"] is not None


@pytest.mark.parametrize(("aw", "reactions"), [
    (0.2, ["not uncomfortable"]), (0.4, ["a little uncomfortable"]), (0.55, ["a little uncomfortable",
                                                                             "fairly uncomfortable"]),
    (0.9, ["fairly uncomfortable", "uncomfortable"]), (1.118, ["uncomfortable"]),
    (1.3, ["uncomfortable", "very uncomfortable"]), (2.2, ["very uncomfortable", "extremely uncomfortable"]),
    (3.0, ["extremely uncomfortable"]),
])
def test_comfort_reactions_of_iso2631_annex_c(aw, reactions):
    assert comfort_reactions(aw) == reactions


def test_health_guidance_caution_zone_of_iso2631_annex_b():
    assert [health_guidance_zone(a) for a in (0.3, 0.45, 0.7, 0.9, 1.2)] == ["below", "within", "within", "within",
                                                                            "above"]
