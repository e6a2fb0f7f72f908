"""Property-based tests (hypothesis) over what meets the outside world: the input gate and its offline
twins, the CDR decoder, the model loader and the command line. Each property holds for every input the
strategies draw: no exception but the documented one, no NaN through, the twins agreeing."""

from __future__ import annotations

import copy
import functools
import math

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from moto_vib_ros import topics as T  # noqa: E402
from moto_vib_ros.cli import main  # noqa: E402
from moto_vib_ros.dsp.conditioning import InputGate, Verdict, reject_values, time_lines, topic_limits  # noqa: E402
from moto_vib_ros.model.files import ModelConfigError, model_from_dict  # noqa: E402
from moto_vib_ros.model.keys import load_yaml_limited  # noqa: E402
from moto_vib_ros.recording.cdr import DOUBLES, SCALAR_INDEX, decode_doubles, decode_scalars  # noqa: E402

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(st.lists(floats, min_size=1, max_size=200), st.sampled_from(sorted(T.INPUT_TYPES)))
def test_the_offline_value_check_is_the_gates(values, topic):
    limit, offset = topic_limits(topic)
    keep, counts = reject_values(values, limit, offset)
    gate = InputGate(topic, limit, offset)
    verdicts = [gate.check(1.0 + 0.01 * i, v) for i, v in enumerate(values)]  # stamps on one line
    assert [v is not Verdict.REJECT for v in verdicts] == keep.tolist()
    assert dict(gate.stats.rejected) == counts
    assert all(math.isfinite(v) and abs(v - offset) <= limit for v, k in zip(values, keep, strict=True) if k)


steps = st.one_of(st.floats(0.0005, 0.02), st.floats(-50.0, 50.0), st.sampled_from([1e8, -1e8, 86400.0]))


@SETTINGS
@given(st.lists(steps, min_size=2, max_size=300))
def test_time_lines_and_the_live_gate_find_the_same_outliers_and_jumps(increments):
    stamps = 1000.0 + np.cumsum(increments)
    line = time_lines(stamps)
    assert line.size == stamps.size and line.min() >= -1
    gate = InputGate("x", limit=1.0)
    verdicts = [gate.check(float(s), 0.0) for s in stamps]
    jumps = [i for i, v in enumerate(verdicts) if v is Verdict.TIME_JUMP]
    starts = [int(np.flatnonzero(line == k)[0]) for k in range(1, int(line.max()) + 1)]
    assert jumps == [s + 2 for s in starts]  # the gate follows a jump once 3 samples confirm it
    for k in range(int(line.max()) + 1):  # each time line is one forward run, up to small steps back
        t = stamps[line == k]
        assert np.all(np.diff(t) >= -1.0)


@SETTINGS
@given(st.sampled_from(sorted(SCALAR_INDEX)), st.lists(st.binary(min_size=0, max_size=400), max_size=20))
def test_cdr_decoding_never_raises_on_garbage(msgtype, datas):
    t, v, ok = decode_scalars(msgtype, datas)
    assert t.shape == v.shape == ok.shape == (len(datas),)
    t, values, ok2 = decode_doubles(msgtype, datas)  # every field (export): the same messages read
    assert values.shape == (len(datas), DOUBLES[msgtype]) and np.array_equal(ok, ok2)


@functools.cache
def _paper_dict():
    from pathlib import Path

    from moto_vib_ros.model import package_share

    path = Path(package_share()) / "config" / "paper_model.yaml"
    return load_yaml_limited(path.read_text(), str(path))


def _mutations():
    return st.tuples(st.integers(0, 10**6), st.one_of(floats, st.integers(-10**12, 10**12), st.text(max_size=5),
                                                      st.none(), st.lists(st.integers(), max_size=3)))


@SETTINGS
@given(st.lists(_mutations(), min_size=1, max_size=4))
def test_the_model_loader_answers_every_mutated_file_with_its_own_error(mutations):
    data = copy.deepcopy(_paper_dict())
    for where, value in mutations:  # put ``value`` at a leaf chosen by ``where``
        leaves = list(_leaves(data))
        parent, key = leaves[where % len(leaves)]
        parent[key] = value
    try:
        model = model_from_dict(data, "mutated.yaml")
    except ModelConfigError as exc:
        assert "mutated.yaml" in str(exc) and "\n" not in str(exc).strip()
        return
    from moto_vib_ros.dynamics.frequency import rider_responses

    curves = rider_responses(model, np.array([1.0, 5.0]))  # a model that loads gives finite curves
    assert np.all(np.isfinite(curves.sth.magnitude)) and np.all(np.isfinite(curves.am.magnitude))


def _leaves(d):
    items = d.items() if isinstance(d, dict) else enumerate(d)
    for k, v in items:
        if isinstance(v, dict | list) and v:
            yield from _leaves(v)
        else:
            yield d, k


words = st.one_of(st.sampled_from(["--out", "--model", "--points", "--f-min", "--daily-hours", "--speed-kmh",
                                   "--rate", "nan", "-5", "inf", "1e308", "0", "x", "", "--", "-h"]),
                  st.text(st.characters(codec="utf-8", exclude_categories=["Cs"]), max_size=8))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(st.sampled_from(["frf", "simulate", "validate", "report", "exposure", "diagnose", "recover", "export",
                        "import", "replay", "layout"]), st.lists(words, max_size=5))
def test_every_command_answers_random_arguments_with_0_or_2(tmp_path, capsys, command, argv):
    import os

    cwd = os.getcwd()
    os.chdir(tmp_path)  # whatever a command writes stays here
    try:
        try:
            code = main([command, *argv])
        except SystemExit as exc:  # -h prints help and exits 0
            code = exc.code
    finally:
        os.chdir(cwd)
    err = capsys.readouterr().err
    assert code in (0, 2), (command, argv, err)
    assert "Traceback" not in err
    if code == 2:
        assert len(err.strip().splitlines()) == 1, err
