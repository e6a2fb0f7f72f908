"""No accepted effect leaves a comparison worse on the held-out part than the model given (Problem.made_worse).

On the bundled SYNTHETIC ride (bags/iso8608_class_c, the paper's plant behind a wheelbase delay): the model
given against itself leaves nothing worse; a rider 30 % heavier (the STH moves by about 1/sqrt(1.3) in
frequency) leaves the rider path (measured seat -> head and force, which no wheelbase residual covers)
worse; a rider 0.05 % heavier changes each held-out cost far
less than its 3 s blocks' noise and leaves nothing worse; and going back to the model given does not leave
the rider path worse.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from moto_vib_ros.analysis.diagnose.finalise import without_worse
from moto_vib_ros.analysis.diagnose.result import Round
from moto_vib_ros.analysis.diagnose.selection import Diagnosis
from moto_vib_ros.model import load_model
from moto_vib_ros.model.effects.rider_mass_scale import RiderMassScale
from moto_vib_ros.recording.dataset import load_bag

BAG = Path(__file__).resolve().parents[3] / "bags" / "iso8608_class_c"


@pytest.fixture(scope="module")
def run():
    model = load_model()
    d = Diagnosis(load_bag(BAG), model)
    return d, d.problem.context(model), model


def test_the_model_given_is_not_worse_than_itself(run):
    d, base, _ = run
    assert d.problem.made_worse(base, base) == []


def test_a_much_heavier_rider_leaves_the_rider_path_worse(run):
    d, base, model = run
    heavy = d.problem.context(model.with_effects(RiderMassScale(1.3)))
    worse = d.problem.made_worse(base, heavy)
    assert {"rider.head", "rider.force"} <= set(worse), worse
    back = d.problem.made_worse(heavy, base)  # the model given is the better one on the rider path
    assert not {"rider.head", "rider.force"} & set(back), back


def test_a_change_within_the_blocks_noise_is_not_worse(run):
    d, base, model = run
    assert d.problem.made_worse(base, d.problem.context(model.with_effects(RiderMassScale(1.0005)))) == []


def test_an_accepted_set_worse_than_the_model_given_loses_its_last_effects(run):
    """The diagnosis's last check (finalise.without_worse): an accepted 30 % heavier rider is taken out again,
    and said in not_reported; a set that is not worse is left as it is."""
    d, base, model = run
    heavy, fine = RiderMassScale(1.3), RiderMassScale(1.0005)
    rounds = [Round(heavy, {}, {}, 0.0, 0.0, 0.0, 0.0)]
    before = len(d.judge.rejected)
    with_heavy = model.with_effects(heavy)
    kept, ctx = without_worse(d.judge, base, with_heavy, d.problem.context(with_heavy), rounds)
    assert kept.effects == model.effects and rounds == [] and d.problem.made_worse(base, ctx) == []
    (said,) = d.judge.rejected[before:]
    assert said["name"] == "rider_mass_scale" and "worse on the held-out part than the model given" in said["reason"]
    rounds = [Round(fine, {}, {}, 0.0, 0.0, 0.0, 0.0)]
    with_fine = model.with_effects(fine)
    kept, _ = without_worse(d.judge, base, with_fine, d.problem.context(with_fine), rounds)
    assert kept.effects == (fine,) and len(rounds) == 1 and len(d.judge.rejected) == before + 1
