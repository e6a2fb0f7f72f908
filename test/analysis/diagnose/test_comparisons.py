"""A comparison is a measured output against one path's prediction, named as the reports name it."""

import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose.comparisons import Comparison, Path
from moto_vib_ros.analysis.diagnose.settings import PATHS


def test_a_comparison_reads_back_from_its_name_and_names_its_streams():
    for key in PATHS.values():
        assert Comparison.parse(str(key)) == key
    head = Comparison(Path.RIDER, "head")
    assert str(head) == "rider.head" and head.topic == T.IMU_HEAD
    assert head.path.realisation == "imu_seat" and head.path.drivers == (T.IMU_SEAT,)
    assert Path.ROAD.realisation == "road" and Path.ROAD.drivers == (T.ROAD_FRONT, T.ROAD_REAR)
    assert {head: 1}[Comparison.parse("rider.head")] == 1  # a value: equal and hashed by its fields


def test_an_unknown_output_or_path_is_refused():
    with pytest.raises(ValueError, match="unknown output 'knee'"):
        Comparison(Path.ROAD, "knee")
    with pytest.raises(ValueError):
        Comparison.parse("wheel.seat")
