"""``moto-vib frf`` end to end: the CSV reproduces the paper's values; figures and reference fit."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys

import numpy as np
import pytest

from moto_vib_ros.cli import FRF_COLUMNS, main
from moto_vib_ros.model import package_share


def _read_frf(path):
    with open(path) as fh:
        rows = [r for r in csv.reader(line for line in fh if not line.startswith("#"))]
    assert tuple(rows[0]) == (*FRF_COLUMNS, "iso5982_sth_mag")
    return np.array([[float(x) if x else np.nan for x in r] for r in rows[1:]])  # ISO 5982: empty off its band


def test_frf_command_reproduces_paper(tmp_path):
    ref = package_share() / "config" / "references" / "paper_text_experimental_points.csv"
    run = subprocess.run(
        [sys.executable, "-m", "moto_vib_ros", "frf", "--out", str(tmp_path), "--reference", str(ref),
         "--f-min", "0.1", "--f-max", "20", "--points", "1991", "--no-log"],
        capture_output=True, text=True, check=True,
    )
    assert "STH  peak 1.371" in run.stdout
    data = _read_frf(tmp_path / "frf.csv")
    f = data[:, 0]
    at = {fi: i for i, fi in enumerate(np.round(f, 6))}
    for fi, sth, am, dpmi in [(0.1, 1.000, 60.70, 38.14), (1.2, 1.073, None, None), (5.0, 1.323, 73.79, 2318.2),
                              (20.0, 0.739, 14.58, 1832.6)]:
        row = data[at[fi]]
        assert row[1] == pytest.approx(sth, rel=0.005)
        if am is not None:
            assert row[3] == pytest.approx(am, rel=0.005)
            assert row[5] == pytest.approx(dpmi, rel=0.005)
    i = np.argmax(data[:, 1])
    assert data[i, 1] == pytest.approx(1.371, rel=0.005) and f[i] == pytest.approx(3.98, abs=0.03)
    i = np.argmax(data[:, 3])
    assert data[i, 3] == pytest.approx(79.24, rel=0.005) and f[i] == pytest.approx(3.68, abs=0.03)
    i = np.argmax(data[:, 5])
    assert data[i, 5] == pytest.approx(2521.8, rel=0.005) and f[i] == pytest.approx(7.24, abs=0.03)
    for q in ("sth", "am", "dpmi"):
        png = tmp_path / f"{q}.png"
        assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["sth"]["peak_magnitude"] == pytest.approx(1.371, rel=0.005)


def test_frf_reference_goodness_of_fit(tmp_path):
    """A reference equal to the model at 3 points gives eps = 1; 10 % above it gives eq. 18 by hand."""
    ref = tmp_path / "ref.csv"
    ref.write_text("# synthetic reference for a test\nquantity,freq_hz,magnitude\n"
                   "sth,1.0,1.0519\nsth,4.0,1.3710\nsth,10.0,0.9332\n"
                   "am,1.0,69.97\nam,4.0,86.76\nam,10.0,42.54\n")
    assert main(["frf", "--out", str(tmp_path / "o"), "--reference", str(ref), "--points", "50"]) == 0
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["sth"]["goodness_of_fit_eq18"]["ref"] == pytest.approx(1.0, abs=2e-4)
    tc = np.array([63.61, 78.87, 38.67])  # model AM at 1, 4, 10 Hz (NOTES.md); reference = 1.1 tc
    by_hand = 1 - np.sqrt(np.sum((0.1 * tc) ** 2) / (3 - 2)) / np.mean(1.1 * tc)
    assert s["am"]["goodness_of_fit_eq18"]["ref"] == pytest.approx(by_hand, abs=2e-3)


def test_bad_reference_file(tmp_path, capsys):
    ref = tmp_path / "bad.csv"
    ref.write_text("quantity,freq_hz,magnitude\nsth,abc,1.0\n")
    assert main(["frf", "--out", str(tmp_path / "o"), "--reference", str(ref)]) == 2
    err = capsys.readouterr().err
    assert "line 2, column 'freq_hz': got 'abc', expected a number" in err


def test_make_samples_refuses_existing_bags_and_version(tmp_path):
    (tmp_path / "rig_sine_sweep").mkdir()
    (tmp_path / "rig_sine_sweep" / "notes.txt").write_text("mine")
    run = subprocess.run([sys.executable, "-m", "moto_vib_ros", "make-samples", "--out", str(tmp_path)],
                         capture_output=True, text=True, check=False)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert "exist already; expected a new --out folder, or --force" in run.stderr
    assert (tmp_path / "rig_sine_sweep" / "notes.txt").read_text() == "mine"
    run = subprocess.run([sys.executable, "-m", "moto_vib_ros", "--version"], capture_output=True, text=True,
                         check=False)
    assert run.returncode == 0 and run.stdout.startswith("moto-vib ")


def test_make_samples_regenerates_the_committed_bags(tmp_path):
    """`make-samples` rebuilds bags/ from its recipe: every message with the same topic, log time and
    CDR layout, values equal to 1e-10 of each stream's largest value (on the machine that wrote them byte for
    byte, file included; another CPU's floating-point kernels differ in the last bits, which the 4 kHz
    integration carries: on an AMD EPYC up to 2.2e-11 m/s^2 in the IMUs, whose values reach 5-12 m/s^2, and
    6.6e-10 N in the force, whose values reach 600 N; a 1e-12 tolerance per value failed there)."""
    from moto_vib_ros.model import package_share
    from moto_vib_ros.recording.bagio import read_raw

    assert main(["make-samples", "--out", str(tmp_path)]) == 0
    for name in ("iso8608_class_c", "rig_sine_sweep"):
        committed = package_share() / "bags" / name
        new, old = list(read_raw(tmp_path / name)), list(read_raw(committed))
        assert len(new) == len(old) > 100000
        same = True
        largest: dict[str, float] = {}  # per stream: the largest committed value and the largest difference
        worst: dict[str, float] = {}
        for (t1, m1, ns1, d1), (t2, m2, ns2, d2) in zip(new, old, strict=True):
            assert (t1, m1, ns1, len(d1)) == (t2, m2, ns2, len(d2))
            # CDR: 4-byte encapsulation, stamp, frame string; then float64 fields aligned to 8
            n_str = int.from_bytes(d2[12:16], "little")
            start = 4 + -(-(12 + n_str) // 8) * 8
            b = np.frombuffer(d2[start:], "<f8")
            largest[t1] = max(largest.get(t1, 0.0), float(np.abs(b).max()))
            if d1 != d2:
                same = False
                assert d1[:start] == d2[:start], t1
                a = np.frombuffer(d1[start:], "<f8")
                worst[t1] = max(worst.get(t1, 0.0), float(np.abs(a - b).max()))
        for topic, diff in worst.items():
            assert diff <= 1e-10 * largest[topic], (topic, diff, largest[topic])
        if same:
            assert (tmp_path / name / f"{name}_0.mcap").read_bytes() == (committed / f"{name}_0.mcap").read_bytes()
        assert (tmp_path / name / "metadata.yaml").read_text() == (committed / "metadata.yaml").read_text()


class _Terminal(io.StringIO):
    """TEST DOUBLE of a terminal's stderr: a StringIO that says it is a TTY (80 columns)."""

    def isatty(self) -> bool:
        return True


def test_bag_reading_shows_a_bar_with_its_total_on_a_terminal_only(monkeypatch):
    from moto_vib_ros.model import package_share
    from moto_vib_ros.progress import reading_progress
    from moto_vib_ros.recording.dataset import load_bag

    bag = package_share() / "bags" / "iso8608_class_c"
    monkeypatch.setenv("COLUMNS", "100")
    for tty, shown in ((True, True), (False, False)):
        err = _Terminal() if tty else io.StringIO()
        monkeypatch.setattr(sys, "stderr", err)
        with reading_progress(True):
            load_bag(bag)
        text = err.getvalue()
        assert ("reading iso8608_class_c" in text and "/113k" in text) is shown, text[-300:]
    err = _Terminal()
    monkeypatch.setattr(sys, "stderr", err)
    load_bag(bag)  # outside a command (a lab's script): no bar
    assert err.getvalue() == ""
