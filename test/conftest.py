"""Shared fixtures: the paper's model and its state-space forms."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # the shared plants and helpers, for tests in every subfolder

from moto_vib_ros.dynamics.statespace import StateSpace, road_state_space
from moto_vib_ros.model import Model, load_model


@pytest.fixture(scope="session")
def paper_model() -> Model:
    return load_model()


@pytest.fixture(scope="session")
def road_ss(paper_model: Model) -> StateSpace:
    return road_state_space(paper_model)
