"""Lab files at real size: the CSV parse by pyarrow against the line-by-line reader, and bags written a
chunk at a time against the message-by-message recording (the mcap library's own writer).

The files and streams are SYNTHETIC (seeded noise)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from moto_vib_ros import topics as T
from moto_vib_ros.recording import bagio, lab_csv_arrow
from moto_vib_ros.recording.bagio import BagRecorder
from moto_vib_ros.recording.contract_bag import CHUNK_MESSAGES, encode_contract, write_contract_bag
from moto_vib_ros.recording.lab_formats import LabFileError, read_table

pytest.importorskip("pyarrow")

ROWS = 20_000
G_ = 9.80665  # the g of a "g" unit (ISO 80000-3)
rng = np.random.default_rng(5)
T_S, A, B = np.arange(ROWS) / 400.0, rng.normal(1.0, 0.1, ROWS), rng.normal(800.0, 50.0, ROWS)


def _text(sep: str, decimal: str = ".", units: str | None = None, newline: str = "\n", last_newline: bool = True,
          empty_every: int = 0, quoted: bool = False, clock: bool = False) -> str:
    head = ["clock" if clock else "t", "a", "b"]
    lines = [sep.join(head)] + ([sep.join(units.split(","))] if units else [])
    for i in range(ROWS):
        t = (str(np.datetime64("2025-06-14T10:00:00.000000") + np.timedelta64(2500 * i, "us")).replace("T", " ")
             if clock else f"{T_S[i]:.4f}")
        a = "" if empty_every and i % empty_every == 3 else f"{A[i]:.6f}"
        cells = [t, a, f"{B[i]:.3f}"]
        if decimal == ",":
            cells = [c.replace(".", ",") for c in cells] if not clock else [cells[0], *(c.replace(".", ",")
                                                                                       for c in cells[1:])]
        if quoted:
            cells = [f'"{c}"' for c in cells]
        lines.append(sep.join(cells))
    return newline.join(lines) + (newline if last_newline else "")


LAYOUTS = {
    "comma": dict(sep=","),
    "semicolon, decimal commas, a units row": dict(sep=";", decimal=",", units="[s],[g],[N]"),
    "spaces": dict(sep=" "),
    "tabs, CRLF, no newline at the end": dict(sep="\t", newline="\r\n", last_newline=False),
    "empty cells": dict(sep=",", empty_every=97),
    "quoted numbers": dict(sep=",", quoted=True),
    "a date-time clock": dict(sep=",", clock=True),
}


def _without_pyarrow(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # an import of it raises ImportError
    monkeypatch.setitem(sys.modules, "pyarrow.csv", None)


@pytest.mark.parametrize("layout", list(LAYOUTS))
def test_pyarrow_reads_every_layout_as_the_line_reader_does(tmp_path, monkeypatch, layout):
    """The same columns (bit for bit, NaN where a cell is empty), file lines, units and notes; and the
    parse was pyarrow's, not the fallback."""
    path = tmp_path / "log.csv"
    path.write_bytes(_text(**LAYOUTS[layout]).encode())
    needed = ["clock" if LAYOUTS[layout].get("clock") else "t", "a", "b"]
    spy = []
    real = lab_csv_arrow.read
    monkeypatch.setattr(lab_csv_arrow, "read", lambda *a: spy.append(real(*a)) or spy[-1])
    fast = read_table(path, needed)
    assert spy and spy[0] is not None, "pyarrow's parse was not taken"
    monkeypatch.undo()
    _without_pyarrow(monkeypatch)
    slow = read_table(path, needed)
    assert fast.header == slow.header and fast.units == slow.units and fast.notes == slow.notes
    assert fast.date_time_columns == slow.date_time_columns
    np.testing.assert_array_equal(fast.rows, slow.rows)
    for name in needed:
        np.testing.assert_array_equal(fast.columns[name], slow.columns[name])
    assert slow.columns["b"].size == ROWS and np.count_nonzero(np.isnan(slow.columns["a"])) == (
        len(range(3, ROWS, 97)) if LAYOUTS[layout].get("empty_every") else 0)


@pytest.mark.parametrize(("damage", "said"), [
    (lambda lines: lines.insert(5000, ""), None),  # a blank line: read, and the lines after it counted right
    (lambda lines: lines.__setitem__(12000, "1.0,2.0"), "line 12001: 2 cells, expected 3"),
    (lambda lines: lines.__setitem__(15000, "1.0,abc,2.0"), "line 15001, column 'a': got 'abc', expected a number"),
    (lambda lines: lines.__setitem__(9000, "1.0,1.5,2,5"), None),  # a cell more than the header: read as before
])
def test_a_file_pyarrow_does_not_take_is_read_or_refused_as_before(tmp_path, monkeypatch, damage, said):
    """Blank lines, short rows and bad cells: the same table, or the same one-line error naming the line,
    with pyarrow installed as without it."""
    lines = _text(",").splitlines()
    damage(lines)
    path = tmp_path / "log.csv"
    path.write_text("\n".join(lines) + "\n")

    def read():
        try:
            return read_table(path, ["t", "a", "b"])
        except LabFileError as exc:
            return str(exc)

    fast = read()
    _without_pyarrow(monkeypatch)
    slow = read()
    if said is not None:
        assert fast == slow and said in fast, (fast, slow)
        return
    assert not isinstance(fast, str) and not isinstance(slow, str), (fast, slow)
    np.testing.assert_array_equal(fast.rows, slow.rows)
    for name in ("t", "a", "b"):
        np.testing.assert_array_equal(fast.columns[name], slow.columns[name])


def _streams() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Three rates, a stream with samples left out (its times not every row's), two streams on one clock."""
    out = {}
    for topic, rate in ((T.IMU_SEAT, 400.0), (T.IMU_HEAD, 250.0), (T.ROAD_FRONT, 200.0)):
        t = 1.75e9 + np.arange(int(60 * rate)) / rate
        out[topic] = (t, rng.normal(9.81 if topic.startswith("/imu") else 0.0, 0.5, t.size))
    keep = rng.random(out[T.IMU_HEAD][0].size) > 0.01
    out[T.IMU_HEAD] = (out[T.IMU_HEAD][0][keep], out[T.IMU_HEAD][1][keep])
    t = 1.75e9 + np.arange(6000) / 100.0
    out[T.SEAT_FORCE], out[T.SPEED] = (t, rng.normal(800, 40, t.size)), (t, rng.normal(12, 1, t.size))
    return out


def _by_message(path: Path, streams: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """The reference: every message through ``BagRecorder.write`` (the mcap library's ``add_message``)."""
    events = sorted((float(ti), topic, float(vi)) for topic, (t, v) in streams.items()
                    for ti, vi in zip(t, v, strict=True))
    with BagRecorder(path, split_duration_s=0, flush_period_s=1e9, custom_data={"synthetic": "true"}) as rec:
        for topic in streams:
            rec.add_topic(topic, T.INPUT_TYPES[topic])
        for t, topic, v in events:
            rec.write(topic, round(t * 1e9), encode_contract(topic, t, v, "test_", 0.0009))


def _messages(bag: Path) -> list[tuple[str, int, bytes]]:
    with AnyReader([bag]) as reader:
        return [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]


@pytest.mark.parametrize("blocks", [True, False], ids=["chunks by numpy", "the library's chunks"])
def test_a_bag_written_a_chunk_at_a_time_holds_the_recorded_messages(tmp_path, monkeypatch, blocks):
    """Every message, its time, its bytes and its place in the order equal the message-by-message
    recording's, read by rosbags; the chunk CRCs check out with mcap's reader; metadata.yaml says the same.
    Without the chunk path (an mcap whose layout the check refuses) the library's chunks are written."""
    streams = _streams()
    if not blocks:
        monkeypatch.setattr(bagio, "block_path_works", lambda: False)
    ref, got = tmp_path / "ref", tmp_path / "got"
    _by_message(ref, streams)
    write_contract_bag(got, streams, {"synthetic": "true"}, "test_", 0.0009)
    expected = _messages(ref)
    assert len(expected) == sum(t.size for t, _ in streams.values()) > 3 * CHUNK_MESSAGES
    assert _messages(got) == expected
    with open(got / "got_0.mcap", "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        assert sum(1 for _ in reader.iter_messages()) == len(expected)
        assert reader.get_summary().statistics.chunk_count >= (4 if blocks else 1)
    meta = [yaml.safe_load((b / "metadata.yaml").read_text())["rosbag2_bagfile_information"] for b in (ref, got)]
    for m in meta:
        m.pop("relative_file_paths")
        for f in m["files"]:
            f.pop("path")
    assert meta[0] == meta[1]


def test_the_chunk_path_check_compares_with_the_library(monkeypatch):
    """The once-per-process check finds this mcap's layout right, and a chunk written wrongly wrong."""
    from moto_vib_ros.recording import mcap_blocks

    mcap_blocks.block_path_works.cache_clear()
    assert mcap_blocks.block_path_works()
    real = mcap_blocks._records

    def one_log_time_off(parts):
        buf, index = real(parts)
        buf = buf.copy()
        buf[15] ^= 1  # the first record's log time (after opcode, length, channel id, sequence)
        return buf, index

    monkeypatch.setattr(mcap_blocks, "_records", one_log_time_off)
    mcap_blocks.block_path_works.cache_clear()
    assert not mcap_blocks.block_path_works()
    monkeypatch.undo()
    mcap_blocks.block_path_works.cache_clear()
    assert mcap_blocks.block_path_works()


# Long: one table written in each format and its import compared with the CSV's column by column.
@pytest.mark.parametrize("fmt", ["parquet", "feather", "h5"])
def test_parquet_feather_and_hdf5_tables_import_as_their_csv_does(tmp_path, capsys, fmt):
    """A 300 s, 400 Hz table (120 000 rows) a lab's pandas script wrote: the same bag as the CSV of the same
    values (read by the CSV reader); HDF5 with the time as a date-time index. A damaged file, a text column
    and a file of two tables are one line each."""
    import pandas as pd

    from moto_vib_ros.cli import main
    from moto_vib_ros.recording.dataset import load_bag

    if fmt == "h5":
        pytest.importorskip("tables")
    n, rate = 120_000, 400.0
    t = np.arange(n) / rate
    seat = np.round(1.0 + 0.05 * np.sin(2 * np.pi * 3.0 * t) + rng.normal(0, 0.01, n), 6)
    df = pd.DataFrame({"time_s": t, "seat_g": seat})
    csv_path = tmp_path / "ride.csv"
    df.to_csv(csv_path, index=False, float_format="%.17g")
    mapping = tmp_path / "m.yaml"
    mapping.write_text(yaml.safe_dump({"time": {"column": "time_s", "unit": "s", "start": "2025-06-14T10:00:00Z"},
                                       "topics": {"/imu/seat": {"column": "seat_g", "unit": "g"}}}))
    path = tmp_path / f"ride.{fmt}"
    if fmt == "parquet":
        df.to_parquet(path)
    elif fmt == "feather":
        df.to_feather(path)
    else:  # time as the index, date-times as pandas writes them
        clock = pd.DatetimeIndex(pd.Timestamp("2025-06-14 10:00:00") + pd.to_timedelta(np.arange(n) * 2500, "us"),
                                 name="clock")
        df.drop(columns="time_s").set_index(clock).to_hdf(path, key="ride")
        mapping.write_text(yaml.safe_dump({"time": {"column": "clock"},
                                           "topics": {"/imu/seat": {"column": "seat_g", "unit": "g"}}}))
    for src, bag in ((csv_path, tmp_path / "from_csv"), (path, tmp_path / "from_table")):
        m = mapping if src == path else tmp_path / "m_csv.yaml"
        if src == csv_path:
            m.write_text(yaml.safe_dump({"time": {"column": "time_s", "unit": "s", "start": "2025-06-14T10:00:00Z"},
                                         "topics": {"/imu/seat": {"column": "seat_g", "unit": "g"}}}))
        assert main(["import", str(src), "--mapping", str(m), "--out", str(bag), "--quiet"]) == 0
    want, got = (load_bag(tmp_path / b).streams[T.IMU_SEAT] for b in ("from_csv", "from_table"))
    assert got.t.size == n
    np.testing.assert_allclose(got.t, want.t, atol=1e-6)
    np.testing.assert_array_equal(got.v, want.v)
    capsys.readouterr()
    bad = tmp_path / f"bad.{fmt}"
    bad.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    text = tmp_path / f"text.{fmt}"
    words = df.assign(seat_g=["n/a"] * n)
    if fmt == "parquet":
        words.to_parquet(text)
    elif fmt == "feather":
        words.to_feather(text)
    else:
        words.to_hdf(text, key="a")
        df.to_hdf(text.with_name("two.h5"), key="b")
        df.to_hdf(text.with_name("two.h5"), key="c")
    cases = [(bad, f"not a readable {'HDF5' if fmt == 'h5' else fmt.capitalize()} file"),
             (text, "column 'seat_g' holds text values; expected numbers")]
    if fmt == "h5":
        cases = [cases[0], (text.with_name("two.h5"), "2 tables (/b, /c); expected an HDF5 file of one pandas table")]
    for src, said in cases:
        m = tmp_path / "m_csv.yaml"
        assert main(["import", str(src), "--mapping", str(m), "--out", str(tmp_path / "refused"), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert said in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
        assert not (tmp_path / "refused").exists()


def _preamble_file(path: Path, n: int, comments: bool, bad_row: int | None = None) -> np.ndarray:
    """A DAQ's export: three preamble lines, a ';' header, a units row, decimal commas, 500 Hz, and (with
    ``comments``) a '#' line every 10 000 rows. Returns the seat values in g."""
    seat = np.round(1.0 + 0.05 * np.sin(2 * np.pi * 2.0 * np.arange(n) / 500.0), 6)
    lines = ["Logger DX-4 export", "Serial: 0815;Channels: 2", "Sample rate: 500 Hz", "Zeit;Sitz", "ms;g"]
    for i in range(n):
        if comments and i % 10_000 == 5_000:
            lines.append("# marker: pothole")
        cell = "x,1" if i == bad_row else f"{seat[i]:.6f}".replace(".", ",")
        lines.append(f"{2.0 * i:.1f}".replace(".", ",") + ";" + cell)
    path.write_text("\n".join(lines) + "\n")
    return seat


@pytest.mark.parametrize("comments", [False, True], ids=["a preamble", "a preamble and comment lines"])
def test_a_csv_block_in_the_mapping_says_how_the_file_is_written(tmp_path, capsys, monkeypatch, comments):
    """120 000 rows after a preamble, imported as the mapping's ``csv:`` block says (delimiter, decimal
    commas, units row, preamble lines, comments); what the mapping said is not repeated as detected. A bad
    cell is named by its line in the file, comment and preamble lines counted."""
    from moto_vib_ros.cli import main
    from moto_vib_ros.recording.dataset import load_bag

    n = 120_000
    path = tmp_path / "daq.csv"
    seat = _preamble_file(path, n, comments)
    block = {"delimiter": ";", "decimal": ",", "units_row": True, "skip_rows": 3}
    if comments:
        block["comment"] = "#"
    mapping = tmp_path / "m.yaml"
    mapping.write_text(yaml.safe_dump({"csv": block, "time": {"column": "Zeit", "unit": "ms",
                                                             "start": "2025-06-14T10:00:00Z"},
                                       "topics": {"/imu/seat": {"column": "Sitz", "unit": "g"}}}))
    spy = []
    real = lab_csv_arrow.read
    monkeypatch.setattr(lab_csv_arrow, "read", lambda *a: spy.append(real(*a)) or spy[-1])
    assert main(["import", str(path), "--mapping", str(mapping), "--out", str(tmp_path / "bag")]) == 0
    out = capsys.readouterr().out
    assert "decimal commas" not in out and "units row" not in out and "delimiter" not in out, out
    assert bool(spy and spy[0] is not None) is not comments  # pyarrow reads it unless comments need the lines
    s = load_bag(tmp_path / "bag").streams[T.IMU_SEAT]
    assert s.t.size == n
    np.testing.assert_allclose(s.t - 1749895200.0, np.arange(n) / 500.0, atol=1e-6)
    np.testing.assert_allclose(s.v, G_ * seat, rtol=1e-12)
    bad_row = 70_000
    _preamble_file(path, n, comments, bad_row=bad_row)
    assert main(["import", str(path), "--mapping", str(mapping), "--out", str(tmp_path / "b2"), "--quiet"]) == 2
    line = 5 + bad_row + 1 + (bad_row // 10_000 + (bad_row % 10_000 > 5_000) if comments else 0)
    err = capsys.readouterr().err
    assert f"line {line}, column 'Sitz': got 'x,1', expected a number" in err, (line, err)


@pytest.mark.parametrize(("block", "said"), [
    ({"decimal": ","}, "field 'csv.decimal': decimal ',' needs a delimiter other than ','"),
    ({"delimiter": ";;"}, "field 'csv.delimiter': got ';;', expected one character"),
    ({"skip_rows": -1}, "field 'csv.skip_rows': got -1, expected a whole number of lines"),
    ({"units_row": "yes"}, "field 'csv.units_row': got 'yes', expected true or false"),
    ({"sep": ";"}, "field 'csv.sep': unknown key"),
    ({"comment": ";", "delimiter": ";"}, "field 'csv.comment': the same character as csv.delimiter"),
])
def test_a_wrong_csv_block_is_refused_naming_its_key(tmp_path, capsys, block, said):
    from moto_vib_ros.cli import main

    path = tmp_path / "x.csv"
    path.write_text("t;a\n0;1\n1;2\n")
    mapping = tmp_path / "m.yaml"
    mapping.write_text(yaml.safe_dump({"csv": block, "time": {"column": "t"},
                                       "topics": {"/imu/seat": {"column": "a"}}}))
    assert main(["import", str(path), "--mapping", str(mapping), "--out", str(tmp_path / "bag"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert said in err and len(err.strip().splitlines()) == 1, err
