"""Every figure the commands write has labelled axes with units, and the diagnosis draws its residual
spectra over the analysis band only. Figures are inspected as they are saved."""

from __future__ import annotations

import re
from pathlib import Path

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
                labels = [line.get_label() for line in ax.lines]
                assert "noise floor (sensors alone)" in labels, (path, labels)  # what the residual is judged by
            if "frequency" in ax.get_xlabel().lower():
                assert ax.get_xscale() == "log", f"{path}: a linear frequency axis"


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
    if argv[0] == "frf":
        return
    # beside report.md, one self-contained page: its tables, and every figure it names embedded
    out = Path(argv[argv.index("--out") + 1].format(tmp=tmp_path))
    page = (out / "report.html").read_text()
    names = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", (out / "report.md").read_text())
    assert names and page.count('src="data:image/png;base64,') == len(names), names
    assert "<table>" in page and 'src="' + names[0] not in page
    if argv[0] == "validate":  # eps of eq. 18 on each validation plot
        titles = [fig._suptitle.get_text() for _, fig in saved if fig._suptitle is not None]
        assert any("ε (eq. 18) = 0." in t for t in titles), titles
    if argv[0] == "diagnose":  # --no-figures: the same diagnosis and reports, no PNG drawn
        import json

        n = len(saved)
        assert main(["diagnose", str(BAG), "--out", str(tmp_path / "plain"), "--quiet", "--no-figures"]) == 0
        assert len(saved) == n and not list((tmp_path / "plain").glob("*.png"))
        drawn, plain = (json.loads((d / "diagnosis.json").read_text()) for d in (out, tmp_path / "plain"))
        assert plain.pop("figures") == [] and drawn.pop("figures")
        assert plain == {**drawn, "model": plain["model"]}  # the model's path names its folder
        assert "![" not in (tmp_path / "plain" / "report.md").read_text()
        assert (tmp_path / "plain" / "report.html").exists()


def test_a_reference_keeps_its_marker_and_colour_in_both_panels(tmp_path):
    """A reference without phase before one with it: the second is drawn alike in magnitude and phase."""
    import numpy as np

    from moto_vib_ros.analysis.figures import plot_response
    from moto_vib_ros.analysis.reference import Reference
    from moto_vib_ros.dsp.response import FrequencyResponse
    from moto_vib_ros.dynamics.frequency import rider_responses
    from moto_vib_ros.model import load_model

    f = np.geomspace(0.5, 20, 12)
    model = rider_responses(load_model(), f)
    a, b = Reference("a.csv", "a"), Reference("b.csv", "b")  # (path, label): a without phase, b with it
    a.curves["sth"] = FrequencyResponse(f, np.abs(model.sth.value), name="sth", phase_known=False)
    b.curves["sth"] = FrequencyResponse(f, model.sth.value * 1.1, name="sth")
    fig = plot_response("sth", [("model", model.sth)], [a, b], tmp_path / "sth.png")
    mag, phase = fig.axes[0], fig.axes[1]
    drawn = {ax: {line.get_label(): (line.get_marker(), line.get_color()) for line in ax.lines} for ax in (mag, phase)}
    assert drawn[mag]["b"] == drawn[phase]["b"] and drawn[mag]["a"] != drawn[mag]["b"]
    assert "a" not in drawn[phase]


def test_the_exposure_figure_compares_like_with_like(tmp_path):
    """The daily action and limit values are drawn as the a_w that reaches them over the day's riding
    (A(8) = a_w sqrt(T / 8 h)) beside the overall r.m.s. from the start, whose end is the ride's a_w."""
    import numpy as np

    from moto_vib_ros.analysis.figures import plot_exposure

    rng = np.random.default_rng(2)
    t = np.arange(20_000) / 100.0
    aw = rng.normal(0.0, 0.6, t.size)
    running = np.sqrt(np.convolve(aw**2, np.ones(100) / 100, mode="same"))
    aw_rms = float(np.sqrt(np.mean(aw**2)))
    fig = plot_exposure([(t, aw, running)], aw_rms, 0.5, 1.15, "test", tmp_path / "e.png", daily_exposure_h=2.0)
    lines = {line.get_label(): line for line in fig.axes[1].lines}
    assert lines["overall r.m.s. from the start"].get_ydata()[-1] == pytest.approx(aw_rms, rel=1e-12)
    action = next(v for k, v in lines.items() if k.startswith("a_w giving the action value"))
    limit = next(v for k, v in lines.items() if k.startswith("a_w giving the limit value"))
    assert action.get_ydata()[0] == pytest.approx(0.5 * 2.0) and limit.get_ydata()[0] == pytest.approx(1.15 * 2.0)
    assert not any(k.startswith("a_w giving") for k in (line.get_label() for line in fig.axes[0].lines))

