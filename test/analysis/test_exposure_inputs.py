"""Exposure on a seat IMU with bad samples: they are left out and counted by the node's own reasons,
never turned into NaN or 'never' (SYNTHETIC rides: the bundled sample bag with samples spoilt)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.cli import main
from moto_vib_ros.model import package_share
from moto_vib_ros.recording.dataset import load_bag
from moto_vib_ros.synthetic.sample_bags import write_input_bag

NATIVE = package_share() / "bags" / "iso8608_class_c"


def _spoilt(tmp_path, share_nan: float, absurd: int, seed: int = 3):
    ride = load_bag(NATIVE)
    s = ride.streams[T.IMU_SEAT]
    v = s.v.copy()
    rng = np.random.default_rng(seed)
    idx = rng.choice(v.size, int(share_nan * v.size) + absurd, replace=False)
    v[idx[: int(share_nan * v.size)]] = np.nan
    v[idx[int(share_nan * v.size):]] = 600.0  # 60 g: a unit or scaling error, not a ride
    bag = write_input_bag(tmp_path / "spoilt", {T.IMU_SEAT: (s.t, v)}, "SYNTHETIC sample ride, seat IMU spoilt")
    return bag, int(share_nan * v.size)


def test_two_percent_nan_samples_give_the_clean_exposure(tmp_path, capsys):
    bag, n_nan = _spoilt(tmp_path, 0.02, absurd=5)
    assert main(["exposure", str(bag), "--out", str(tmp_path / "e")]) == 0
    res = json.loads((tmp_path / "e" / "exposure.json").read_text())
    assert main(["exposure", str(NATIVE), "--out", str(tmp_path / "clean")]) == 0
    clean = json.loads((tmp_path / "clean" / "exposure.json").read_text())["offline"]
    assert res["excluded_samples"] == {"non_finite": n_nan, "out_of_range": 5}
    for k in ("aw_rms", "a8", "vdv"):
        assert np.isfinite(res["offline"][k])
        assert res["offline"][k] == pytest.approx(clean[k], rel=0.01), k
    assert np.isfinite(res["offline"]["time_to_action_a8_s"])
    report = (tmp_path / "e" / "report.md").read_text()
    assert f"non_finite {n_nan}, out_of_range 5" in report
    table = report[report.index("| quantity"):]
    assert "never" not in table and "nan" not in table.lower()


def test_mostly_bad_samples_are_an_error_not_a_result(tmp_path, capsys):
    bag, _ = _spoilt(tmp_path, 0.6, absurd=0)
    assert main(["exposure", str(bag), "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err
    assert "left out (non_finite:" in err and "expected a mostly valid seat acceleration" in err
    assert not (tmp_path / "e" / "exposure.json").exists()
