"""Every figure the commands write has labelled axes with units, and the diagnosis draws its residual
spectra over the analysis band only. Figures are inspected as they are saved."""

from __future__ import annotations

import re

import matplotlib.figure
import pytest

from moto_vib_ros.analysis.diagnose.settings import BAND_HZ
from moto_vib_ros.cli import main
from moto_vib_ros.model import package_share

BAG = package_share() / "bags" / "iso8608_class_c"
UNIT = re.compile(r"\[[^\]]+\]|coherence")  # "[m/s^2]", "[-]", "[kg]" ...; coherence is unitless by name


@pytest.fixture
def saved(monkeypatch):
    figures = []
    real = matplotlib.figure.Figure.savefig

    def spy(fig, path, *args, **kwargs):
        figures.append((str(path), fig))
        return real(fig, path, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    return figures


def _check(figures):
    assert figures
    for path, fig in figures:
        axes = [ax for ax in fig.axes if ax.lines or ax.collections]
        for ax in axes:
            assert UNIT.search(ax.get_ylabel()), f"{path}: y axis {ax.get_ylabel()!r} names no unit"
        assert any(UNIT.search(ax.get_xlabel()) for ax in axes), f"{path}: no x axis names its unit"
        for ax in axes:
            if "PSD" in ax.get_ylabel():
                lo, hi = ax.get_xlim()
                assert lo == pytest.approx(BAND_HZ[0]) and hi == pytest.approx(BAND_HZ[1]), path


@pytest.mark.parametrize("argv", [
    ["frf", "--out", "{tmp}/frf"],
    ["report", str(BAG), "--out", "{tmp}/report"],
    ["exposure", str(BAG), "--out", "{tmp}/exposure"],
    ["validate", str(BAG), "--out", "{tmp}/validate"],
    ["diagnose", str(BAG), "--out", "{tmp}/diagnosis", "--quiet"],
], ids=["frf", "report", "exposure", "validate", "diagnose"])
def test_every_figure_has_labelled_axes_with_units(tmp_path, saved, argv):
    assert main([a.format(tmp=tmp_path) for a in argv]) == 0
    _check(saved)
