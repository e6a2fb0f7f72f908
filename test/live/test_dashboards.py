"""The Foxglove layout (config/foxglove_layout.json) against the topic contract: every plotted path is a
real field of a topic the node reads or writes, measured and predicted share a panel only on one
gravity convention, spectra are drawn against frequency in Hz from the data (no bin count written in
the layout), and every panel is placed."""

from __future__ import annotations

import json
import re

import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.model import package_share
from moto_vib_ros.recording.bagio import TYPESTORE

LAYOUT = json.loads((package_share() / "config" / "foxglove_layout.json").read_text())
TOPICS = {**T.INPUT_TYPES, **T.OUTPUT_TYPES}


def _field_kind(msgtype: str, fields: list[str]) -> str:
    """Follow ``fields`` (``points[:]`` steps into a sequence) through ``msgtype``; the leaf's base type."""
    kind: object = (2, msgtype)
    for step in fields:
        seq = step.endswith("[:]")
        name = step.removesuffix("[:]")
        nodetype, detail = kind  # type: ignore[misc]
        assert int(nodetype) == 2, f"{name}: not a message"
        defs = dict(TYPESTORE.fielddefs[detail][1])
        assert name in defs, f"{detail} has no field {name!r} (has {', '.join(defs)})"
        kind = defs[name]
        if seq:
            assert int(kind[0]) == 4, f"{name}[:] is not a sequence"
            kind = kind[1][0]
    assert int(kind[0]) == 1, f"{'.'.join(fields)} is not a number"
    return kind[1][0]


def _split(path: str) -> tuple[str, list[str]]:
    topic = max((t for t in TOPICS if path.startswith(t + ".")), key=len, default=None)
    assert topic is not None, f"{path}: no topic of the contract"
    return topic, re.split(r"\.(?![^\[]*\])", path[len(topic) + 1:])


def _panels():
    return [(pid, cfg) for pid, cfg in LAYOUT["configById"].items() if pid.startswith("Plot!")]


@pytest.mark.parametrize(("pid", "cfg"), _panels(), ids=[p for p, _ in _panels()])
def test_every_plotted_path_is_a_numeric_field_of_a_contract_topic(pid, cfg):
    paths = [p["value"] for p in cfg["paths"]] + ([cfg["xAxisPath"]["value"]] if "xAxisPath" in cfg else [])
    for path in paths:
        topic, fields = _split(path)
        assert _field_kind(TOPICS[topic], fields) in ("float32", "float64"), path
    assert re.search(r"\[[^\]]+\]", cfg["title"]), f"{pid}: the title names no unit"


def test_measured_and_predicted_share_a_panel_only_on_one_convention():
    for pid, cfg in _panels():
        topics = {_split(p["value"])[0] for p in cfg["paths"]}
        if topics & {T.PRED_SEAT_ACCEL, T.PRED_HEAD_ACCEL, T.PRED_SEAT_FORCE}:
            # the raw IMU carries +9.81 m/s^2 and the pad the rider's weight; the predictions are dynamic
            assert not topics & set(T.INPUT_TYPES), pid


def test_spectra_are_drawn_against_frequency_from_the_data():
    spectra = [cfg for _, cfg in _panels() if cfg.get("xAxisVal") == "currentCustom"]
    assert len(spectra) == 4  # STH and AM, model and measured side
    for cfg in spectra:
        x_topic, x_fields = _split(cfg["xAxisPath"]["value"])
        assert x_topic in T.CURVE_TOPICS.values() and x_fields[-1] == "x"  # x = f [Hz]
        for p in cfg["paths"]:
            assert _split(p["value"])[0] == x_topic  # each series on its own curve's frequencies
        assert "Hz" in cfg["title"] and not re.search(r"\[\d+:\d+\]", json.dumps(cfg))  # no bin slices
    named = {_split(cfg["xAxisPath"]["value"])[0] for cfg in spectra}
    assert named == set(T.CURVE_TOPICS.values())
    assert any(T.EXPOSURE_TOPICS["measured"] in p["value"] for _, c in _panels() for p in c["paths"])


def test_every_panel_is_placed_in_the_layout():
    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])
    assert sorted(leaves(LAYOUT["layout"])) == sorted(LAYOUT["configById"])


def test_the_layout_for_a_namespaced_node_follows_its_topics(tmp_path, capsys):
    """`moto-vib layout --namespace /bike1`: every path names the topic where a node under __ns:=/bike1
    publishes it (its relative name under the namespace; /diagnostics stays global), nothing else moves."""
    from moto_vib_ros.cli import main

    out = tmp_path / "bike1.json"
    assert main(["layout", "--namespace", "/bike1", "--out", str(out)]) == 0
    moved = json.loads(out.read_text())
    assert moved.keys() == LAYOUT.keys() and moved["configById"].keys() == LAYOUT["configById"].keys()
    for pid, cfg in _panels():
        new = moved["configById"][pid]
        old_paths = [p["value"] for p in cfg["paths"]] + ([cfg["xAxisPath"]["value"]] if "xAxisPath" in cfg else [])
        new_paths = [p["value"] for p in new["paths"]] + ([new["xAxisPath"]["value"]] if "xAxisPath" in new else [])
        for a, b in zip(old_paths, new_paths, strict=True):
            topic, _ = _split(a)
            where = topic if topic in T.GLOBAL_TOPICS else "/bike1/" + T.ros_name(topic)  # as rcl resolves it
            assert b == where + a[len(topic):], (a, b)
        assert new["title"] == cfg["title"]
    assert main(["layout", "--namespace", "/bike1", "--out", str(out)]) == 2  # never overwritten
    assert "exists already" in capsys.readouterr().err
