"""A fitted parameter at its bound is never reported as found (Judge.at_bound).

The intervals here are written by hand, so the rule is checked against numbers worked out on paper: a
value within 3 % of a bound (relative; in log space for a log parameter) or an interval that reaches a
bound is refused, naming the parameter, its value, its interval and the bound; a bound that is the
parameter's null is left to the null rule.
"""

from __future__ import annotations

import numpy as np

from moto_vib_ros.analysis.diagnose.judging import Judge
from moto_vib_ros.analysis.diagnose.refinement import Intervals
from moto_vib_ros.model.effects.attached_mass import AttachedMass
from moto_vib_ros.model.effects.element_change import ElementChange


def _iv(values: dict[str, tuple[float, float, float]]) -> Intervals:
    names = tuple(values)
    v, lo, hi = (np.array([values[k][i] for k in names]) for i in range(3))
    equal_blocks = np.ones((21, len(names), len(names)))  # 20 degrees of freedom
    return Intervals(names, v, lo, hi, np.diag(((hi - lo) / 3.92) ** 2), block_gram=equal_blocks)


def test_a_stiffness_factor_at_its_upper_bound_is_refused():
    # a fork taken for the front tyre: k x 100 [14.7, 100], the bound of 100 inside the interval
    eff = ElementChange(element="tyre_front", stiffness_factor=100.0, damping_factor=None)
    why = Judge.at_bound(eff, _iv({"stiffness_factor": (100.0, 14.7, 100.0)}))
    assert "stiffness_factor 100" in why and "[14.7, 100]" in why and "at its bound 100" in why
    # 97.5 is within 3 % of 100 in log space (ln(100/97.5) = 0.0253 < ln 1.03 = 0.0296) ...
    assert Judge.at_bound(eff, _iv({"stiffness_factor": (97.5, 90.0, 99.0)}))
    # ... 96 is not (ln(100/96) = 0.0408), and its interval stops short of 100
    eff96 = ElementChange(element="tyre_front", stiffness_factor=96.0, damping_factor=None)
    assert Judge.at_bound(eff96, _iv({"stiffness_factor": (96.0, 90.0, 99.0)})) == ""


def test_a_resolved_change_far_from_its_bounds_is_kept():
    eff = ElementChange(element="tyre_rear", stiffness_factor=1.504, damping_factor=None)
    assert Judge.at_bound(eff, _iv({"stiffness_factor": (1.504, 1.421, 1.591)})) == ""


def test_a_body_at_the_mass_bound_is_refused_and_its_null_bound_left_to_the_null_rule():
    # an IMU in g read as m/s^2 fitted a 1000 kg "body": the bound of mass_kg
    heavy = AttachedMass(node="seat", mass_kg=1000.0, frequency_hz=65.0, damping_ratio=0.1)
    why = Judge.at_bound(heavy, _iv({"mass_kg": (1000.0, 870.0, 1000.0), "frequency_hz": (65.0, 60.0, 70.0),
                                        "damping_ratio": (0.1, 0.08, 0.12)}))
    assert "mass_kg 1000 kg" in why and "at its bound 1000" in why and "frequency_hz" not in why
    # a 0.02 kg body is near mass_kg's low bound, which is its null (0): not this rule's to refuse
    light = AttachedMass(node="chassis", mass_kg=0.02, frequency_hz=9.2, damping_ratio=0.05)
    assert Judge.at_bound(light, _iv({"mass_kg": (0.02, 0.01, 0.03), "frequency_hz": (9.2, 9.0, 9.4),
                                         "damping_ratio": (0.05, 0.04, 0.06)})) == ""
    # a mount frequency within 3 % of its 200 Hz bound is refused: the band (to 20 Hz) cannot place it
    stiff = AttachedMass(node="chassis", mass_kg=5.0, frequency_hz=195.0, damping_ratio=0.05)
    assert "frequency_hz 195 Hz" in Judge.at_bound(stiff, _iv({
        "mass_kg": (5.0, 4.0, 6.0), "frequency_hz": (195.0, 150.0, 199.0), "damping_ratio": (0.05, 0.04, 0.06)}))
