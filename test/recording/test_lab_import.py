"""A lab's own CSV logs in, tables out: ``moto-vib import`` and ``moto-vib export``.

The lab files here are written from the bundled SYNTHETIC sample bag in a lab's units (time in ms and
s, road in mm, IMUs in g with gravity, force in kN, speed in km/h), split over three loggers at their
own rates, so the imported bag can be compared with the native one sample by sample.
"""

# Over 400 lines: every logger format and each of its refusals, on one set of lab files.
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from moto_vib_ros import topics as T
from moto_vib_ros.cli import main
from moto_vib_ros.model import package_share
from moto_vib_ros.recording.dataset import load_bag

NATIVE = package_share() / "bags" / "iso8608_class_c"
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
G = 9.80665


@pytest.fixture(scope="module")
def native():
    return load_bag(NATIVE)


def _lab_files(tmp_path, fmt="csv"):
    """The README's example: three loggers written by examples/make_lab_logs.py, its mappings in
    examples/lab_mapping/ (profiler: ms, mm, km/h; body IMUs: ms, g with gravity; seat pad: s, kN, ';').
    As MDF, one file with the three loggers as channel groups and one mapping."""
    run = subprocess.run([sys.executable, str(EXAMPLES / "make_lab_logs.py"), str(NATIVE), str(tmp_path),
                          "--format", fmt], capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stderr
    if fmt == "mdf":
        return [str(tmp_path / "ride.mf4")], ["--mapping", str(EXAMPLES / "lab_mapping" / "mdf_ride.yaml")]
    names = ("profiler", "imu", "pad")
    maps = [x for n in names for x in ("--mapping", str(EXAMPLES / "lab_mapping" / f"{n}.yaml"))]
    return [str(tmp_path / f"{n}.{fmt}") for n in names], maps


def _assert_same_as_native(ride, native, t_atol):
    shift = ride.streams[T.ROAD_FRONT].t[0] - native.streams[T.ROAD_FRONT].t[0]
    assert shift == pytest.approx(1749895200.0 - 1750000000.0, abs=1e-6)  # 2025-06-14T10:00:00Z
    for topic, s in native.streams.items():
        got = ride.streams[topic]
        if topic == T.SPEED:  # logged by the profiler at its rate here
            assert np.median(got.v) == pytest.approx(np.median(s.v), rel=1e-12)
            continue
        np.testing.assert_allclose(got.t - shift, s.t, atol=t_atol)
        np.testing.assert_allclose(got.v, s.v, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("fmt", ["tdms", "mdf"])
def test_tdms_and_mdf_logs_import_as_the_native_bag(tmp_path, native, fmt):
    files, maps = _lab_files(tmp_path, fmt)
    bag = tmp_path / "imported"
    assert main(["import", *files, *maps, "--out", str(bag), "--quiet"]) == 0
    ride = load_bag(bag)
    assert Path(files[0]).name in ride.custom_data["source"]
    # binary float64 channels: the stamps come back to well under a microsecond, not the CSV's text digits
    _assert_same_as_native(ride, native, t_atol=1e-6)


def test_bad_tdms_and_mdf_files_name_what_is_wrong(tmp_path, capsys):
    files, maps = _lab_files(tmp_path / "t", "tdms")
    files_m, maps_m = _lab_files(tmp_path / "m", "mdf")
    bad_map = tmp_path / "bad.yaml"
    bad_map.write_text(yaml.safe_dump({"time": {"column": "time", "unit": "s"},
                                       "topics": {"/imu/seat": {"column": "seat_az"}}}))
    trunc = tmp_path / "trunc.mf4"
    trunc.write_bytes(Path(files_m[0]).read_bytes()[:300])
    junk = tmp_path / "junk.tdms"
    junk.write_bytes(b"TDSm" + bytes(range(256)) * 4)
    cases = [
        ([files_m[0]], ["--mapping", str(bad_map)], "no channel 'seat_az' (did you mean 'seat_az_g'?)"),
        ([str(trunc)], maps_m, "trunc.mf4: not a readable MDF file"),
        ([str(junk)], maps[2:4], "junk.tdms: a TDMS file with no channels (damaged or empty)"),
        ([files[0]], maps[2:4], "no channel 'seat_az_g'"),
        ([str(tmp_path / "x.xlsx")], maps_m, "unknown file type '.xlsx'; expected a CSV"),
    ]
    for i, (fs, ms, message) in enumerate(cases):
        out = tmp_path / f"b{i}"
        code = main(["import", *fs, *ms, "--out", str(out), "--quiet"])
        err = capsys.readouterr().err
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1, (message, err)
        assert not out.exists()


def test_imported_lab_logs_equal_the_native_bag_and_diagnose_alike(tmp_path, native):
    files, maps = _lab_files(tmp_path)
    bag = tmp_path / "imported"
    assert main(["import", *files, *maps, "--out", str(bag), "--quiet"]) == 0
    ride = load_bag(bag)
    assert not ride.synthetic and "imported" in ride.custom_data["source"]
    _assert_same_as_native(ride, native, t_atol=2e-6)  # the CSV's times are written to 1 ns in ms

    # the closed loop finds the same undeclared effect with the same parameters
    assert main(["diagnose", str(bag), "--out", str(tmp_path / "d_imp"), "--quiet"]) == 0
    assert main(["diagnose", str(NATIVE), "--out", str(tmp_path / "d_nat"), "--quiet"]) == 0
    imp, nat = (json.loads((tmp_path / d / "diagnosis.json").read_text()) for d in ("d_imp", "d_nat"))
    assert [e["name"] for e in imp["effects"]] == [e["name"] for e in nat["effects"]] == ["wheelbase_delay"]
    assert imp["effects"][0]["parameters"]["delay_s"] == pytest.approx(nat["effects"][0]["parameters"]["delay_s"],
                                                                       abs=1e-4)
    assert imp["verdict"] == nat["verdict"]
    for k in ("seat_nrmse", "head_nrmse", "force_nrmse"):
        assert imp["error_after"][k] == pytest.approx(nat["error_after"][k], abs=2e-3), k


def test_units_sign_gravity_and_a_rate_instead_of_a_time_column(tmp_path):
    (tmp_path / "a.csv").write_text("seat\tforce\tv\n0.1\t0.5\t36\n-0.2\t0.6\t\n0.3\t0.7\t72\n")
    mapping = {"time": {"rate_hz": 500, "start": "2025-01-01T00:00:00+01:00"},
               "topics": {"/imu/seat": {"column": "seat", "unit": "g", "gravity_included": False, "sign": -1},
                          "/seat/force": {"column": "force", "unit": "kN", "scale": 2.0},
                          "/vehicle/speed": {"column": "v", "unit": "km/h"}}}
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(mapping))
    assert main(["import", str(tmp_path / "a.csv"), "--mapping", str(tmp_path / "m.yaml"), "--out",
                 str(tmp_path / "b"), "--quiet"]) == 0
    ride = load_bag(tmp_path / "b")
    t0 = 1735686000.0  # 2025-01-01T00:00:00+01:00
    np.testing.assert_allclose(ride.streams[T.IMU_SEAT].t, t0 + np.arange(3) / 500, atol=1e-6)
    np.testing.assert_allclose(ride.streams[T.IMU_SEAT].v, G - np.array([0.1, -0.2, 0.3]) * G, rtol=1e-12)
    np.testing.assert_allclose(ride.streams[T.SEAT_FORCE].v, [1000.0, 1200.0, 1400.0], rtol=1e-12)
    np.testing.assert_allclose(ride.streams[T.SPEED].v, [10.0, 20.0], rtol=1e-12)  # the empty cell left out
    assert "/vehicle/speed=1" in ride.custom_data["skipped_non_finite"]


@pytest.mark.parametrize(("csv_text", "mapping", "message"), [
    ("time_ms,seat\n0,1\n", {"time": {"column": "time_ms", "unit": "ms"}, "topics": {"/imu/seat": {"column": "set"}}},
     "no column 'set' (did you mean 'seat'?)"),
    ("time_ms,seat\n0,1\n1,1\n", {"time": {"column": "time_ms", "unit": "msec"},
                                   "topics": {"/imu/seat": {"column": "seat"}}}, "time.unit': got 'msec'"),
    ("time_ms,seat\n0,1\n1,1\n", {"time": {"column": "time_ms", "unit": "ms"},
                                   "topics": {"/imu/seat": {"column": "seat", "unit": "G"}}},
     "topics./imu/seat.unit': got 'G' (did you mean 'g'?), expected one of m/s^2, g"),
    ("time_ms,seat\n0,1\n2,1\n1,1\n", {"time": {"column": "time_ms", "unit": "ms"},
                                       "topics": {"/imu/seat": {"column": "seat"}}},
     "line 4: time 0.001 s does not increase (line 3: 0.002 s)"),
    ("time_ms,seat\n0,1\n1,abc\n", {"time": {"column": "time_ms", "unit": "ms"},
                                     "topics": {"/imu/seat": {"column": "seat"}}},
     "line 3, column 'seat': got 'abc', expected a number"),
    ("time_ms,seat\n0,1\n1,1\n", {"time": {"column": "time_ms", "unit": "ms"},
                                   "topics": {"/imu/seta": {"column": "seat"}}},
     "topics./imu/seta': unknown key (did you mean '/imu/seat'?)"),
    ("time_ms,seat\n0,1\n1,1\n", {"time": {"column": "time_ms", "unit": "ms"},
                                   "topics": {"/road/front": {"column": "seat", "gravity_included": True}}},
     "only an IMU topic has gravity"),
    ("time_ms,seat\n0,1\n1,1_0\n", {"time": {"column": "time_ms", "unit": "ms"},
                                     "topics": {"/imu/seat": {"column": "seat"}}},
     "line 3, column 'seat': got '1_0', expected a number"),
    ("time_ms,seat,seat\n0,1,2\n1,1,2\n", {"time": {"column": "time_ms", "unit": "ms"},
                                              "topics": {"/imu/seat": {"column": "seat"}}},
     "column 'seat' appears 2 times (positions 2, 3); expected each column name once"),
])
def test_bad_lab_files_and_mappings_name_what_is_wrong(tmp_path, capsys, csv_text, mapping, message):
    (tmp_path / "a.csv").write_text(csv_text)
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(mapping))
    code = main(["import", str(tmp_path / "a.csv"), "--mapping", str(tmp_path / "m.yaml"), "--out",
                 str(tmp_path / "b"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "b").exists()


def test_import_never_overwrites(tmp_path, capsys):
    (tmp_path / "a.csv").write_text("t,seat\n0,1\n1,1\n")
    (tmp_path / "m.yaml").write_text(yaml.safe_dump({"time": {"column": "t"},
                                                     "topics": {"/imu/seat": {"column": "seat"}}}))
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "keep.txt").write_text("lab notes")
    assert main(["import", str(tmp_path / "a.csv"), "--mapping", str(tmp_path / "m.yaml"), "--out",
                 str(tmp_path / "b")]) == 2
    assert "already exists" in capsys.readouterr().err
    assert (tmp_path / "b" / "keep.txt").read_text() == "lab notes"


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_export_reads_in_pandas_and_round_trips_through_import(tmp_path, native, fmt):
    out = tmp_path / "tables"
    assert main(["export", str(NATIVE), "--out", str(out), "--format", fmt, "--quiet"]) == 0
    meta = json.loads((out / "export.json").read_text())
    assert set(meta["topics"]) == set(native.streams)
    read = pd.read_csv if fmt == "csv" else pd.read_parquet
    field = {T.ROAD_FRONT: "point.z", T.IMU_SEAT: "linear_acceleration.z", T.IMU_HEAD: "linear_acceleration.z",
             T.SEAT_FORCE: "wrench.force.z", T.SPEED: "twist.linear.x"}
    for topic, s in native.streams.items():
        df = read(out / f"{topic.strip('/').replace('/', '_')}.{fmt}")
        assert df.columns[0] == "stamp_s" and field[topic] in df.columns
        np.testing.assert_array_equal(df["stamp_s"].to_numpy(), s.t)
        np.testing.assert_array_equal(df[field[topic]].to_numpy(), s.v)
    if fmt == "parquet":
        return
    # and back: the exported tables import with a mapping of their own columns
    files, maps = [], []
    for topic in native.streams:
        name = topic.strip("/").replace("/", "_")
        (tmp_path / f"{name}.yaml").write_text(yaml.safe_dump(
            {"time": {"column": "stamp_s", "unit": "s"}, "topics": {topic: {"column": field[topic]}}}))
        files.append(str(out / f"{name}.csv"))
        maps += ["--mapping", str(tmp_path / f"{name}.yaml")]
    assert main(["import", *files, *maps, "--out", str(tmp_path / "again"), "--quiet"]) == 0
    again = load_bag(tmp_path / "again")
    for topic, s in native.streams.items():
        np.testing.assert_allclose(again.streams[topic].t, s.t, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(again.streams[topic].v, s.v)


def test_ride_to_dataframe(native):
    df = native.to_dataframe()
    assert list(df.columns) == ["stamp_s", "topic", "value"]
    assert len(df) == sum(s.t.size for s in native.streams.values())
    assert df["stamp_s"].is_monotonic_increasing
    seat = native.to_dataframe(T.IMU_SEAT)
    np.testing.assert_array_equal(seat["value"].to_numpy(), native.streams[T.IMU_SEAT].v)
    wide = df.pivot_table(index="stamp_s", columns="topic", values="value")
    assert set(wide.columns) == set(native.streams)


def test_frf_csv_reads_with_plain_pandas(tmp_path):
    assert main(["frf", "--out", str(tmp_path), "--points", "20"]) == 0
    df = pd.read_csv(tmp_path / "frf.csv")
    assert list(df.columns)[:2] == ["freq_hz", "sth_mag"] and len(df) == 20
    # ISO 5982:2001 Annex C's STH beside the model's, within its 0.5-20 Hz band: its check value at 20 Hz
    assert df.iso5982_sth_mag.iloc[-1] == pytest.approx(0.495, abs=5e-4) and df.freq_hz.iloc[-1] == 20.0
    assert df.iso5982_sth_mag[df.freq_hz < 0.5].isna().all() and df.iso5982_sth_mag[df.freq_hz >= 0.5].notna().all()
    assert main(["frf", "--out", str(tmp_path / "none"), "--points", "20", "--no-standard-reference"]) == 0
    assert "iso5982_sth_mag" not in pd.read_csv(tmp_path / "none" / "frf.csv").columns
    assert json.loads((tmp_path / "summary.json").read_text())["model_file"] == "default paper model"


def test_a_real_size_record_space_separated_without_a_time_column_imports(tmp_path):
    """The layout of a real tram-floor record: 240 s at 500 Hz, 120 000 rows of ``x y z`` separated by
    spaces, no time column (the rate in the mapping). SYNTHETIC values: N(0, 0.3) m/s^2 about 1 g on z."""
    from moto_vib_ros.recording.lab_import import import_files, mapping_from_dict

    rng = np.random.default_rng(7)
    acc = rng.normal(0.0, 0.3, (120_000, 3)) + np.array([0.0, 0.0, G])
    path = tmp_path / "tram.txt"
    with open(path, "w") as fh:
        fh.write("x y z\n")
        np.savetxt(fh, acc, fmt="%.6f", delimiter=" ")
    mapping = mapping_from_dict({"time": {"rate_hz": 500}, "topics": {"/imu/seat": {"column": "z"}}})
    report = import_files([path], [mapping], tmp_path / "bag", show_progress=True)
    assert report.samples == {"/imu/seat": 120_000}
    ride = load_bag(tmp_path / "bag")
    s = ride.streams[T.IMU_SEAT]
    np.testing.assert_allclose(s.v, np.round(acc[:, 2], 6), atol=1e-12)
    np.testing.assert_allclose(np.diff(s.t), 1 / 500, atol=1e-6)
    assert s.t[-1] - s.t[0] == pytest.approx(239.998, abs=1e-6)


def _waveform_tdms(path, rates, seconds, start="2025-06-14T10:00:00.000000"):
    """A TDMS file written the usual LabVIEW way: waveform channels (wf_increment, wf_start_time), no time
    channel. Each IMU channel holds 1 g plus a 2 Hz sine of 0.1 g, in g."""
    from nptdms import ChannelObject, TdmsWriter

    chans = []
    for name, rate in rates.items():
        t = np.arange(round(seconds * rate)) / rate
        chans.append(ChannelObject("imu", name, 1.0 + 0.1 * np.sin(2 * np.pi * 2.0 * t), properties={
            "wf_increment": 1.0 / rate, "wf_start_time": np.datetime64(start), "wf_start_offset": 0.0}))
    with TdmsWriter(str(path)) as w:
        w.write_segment(chans)


def test_tdms_waveforms_bring_their_own_time_base(tmp_path, capsys):
    """Ten minutes of a 400 Hz seat and a 250 Hz head waveform (240 000 and 150 000 samples) in one file,
    a mapping without a time: each channel gets the stamps its wf_increment and wf_start_time give."""
    tdms = tmp_path / "ride.tdms"
    _waveform_tdms(tdms, {"seat_g": 400.0, "head_g": 250.0}, 600.0)
    topics = {"/imu/seat": {"column": "seat_g", "unit": "g"}, "/imu/head": {"column": "head_g", "unit": "g"}}
    own = tmp_path / "own.yaml"
    own.write_text(yaml.safe_dump({"topics": topics}))
    bag = tmp_path / "bag"
    assert main(["import", str(tdms), "--mapping", str(own), "--out", str(bag), "--quiet"]) == 0
    ride = load_bag(bag)
    start = 1749895200.0  # 2025-06-14T10:00:00Z
    for topic, rate in ((T.IMU_SEAT, 400.0), (T.IMU_HEAD, 250.0)):
        s = ride.streams[topic]
        assert s.t.size == 600 * rate
        np.testing.assert_allclose(s.t - start, np.arange(s.t.size) / rate, atol=1e-6)
        k = np.arange(s.t.size)  # values by sample index: epoch stamps in float64 hold ~0.2 us
        np.testing.assert_allclose(s.v, G * (1.0 + 0.1 * np.sin(2 * np.pi * 2.0 * k / rate)), rtol=1e-12)
    # a rate in the mapping that the waveform contradicts is refused, naming both
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text(yaml.safe_dump({"time": {"rate_hz": 500}, "topics": {"/imu/seat": topics["/imu/seat"]}}))
    out = tmp_path / "wrong_bag"
    assert main(["import", str(tdms), "--mapping", str(wrong), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "a waveform at 400 Hz" in err and "rate_hz 500" in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()
    # the same rate is accepted; a CSV without a time column and no rate_hz is refused
    right = tmp_path / "right.yaml"
    right.write_text(yaml.safe_dump({"time": {"rate_hz": 400}, "topics": {"/imu/seat": topics["/imu/seat"]}}))
    assert main(["import", str(tdms), "--mapping", str(right), "--out", str(tmp_path / "right_bag"), "--quiet"]) == 0
    assert load_bag(tmp_path / "right_bag").streams[T.IMU_SEAT].t[0] == pytest.approx(start, abs=1e-6)
    csv = tmp_path / "x.csv"
    csv.write_text("seat_g\n" + "\n".join("1.0" for _ in range(100)) + "\n")
    seat_only = tmp_path / "seat_only.yaml"
    seat_only.write_text(yaml.safe_dump({"topics": {"/imu/seat": topics["/imu/seat"]}}))
    assert main(["import", str(csv), "--mapping", str(seat_only), "--out", str(tmp_path / "c"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no time base of its own" in err and "time.rate_hz" in err, err


def test_a_european_daq_csv_with_a_units_row_imports_at_real_size(tmp_path, capsys):
    """240 s at 500 Hz (120 000 rows), written as a European DAQ does: ';' between cells, decimal commas, a
    units row under the header. The values come back exactly, the layout is said, and a mapping whose unit
    the units row contradicts is refused naming both."""
    n, rate = 120_000, 500.0
    k = np.arange(n)
    acc_g = 1.0 + 0.05 * np.sin(2 * np.pi * 3.0 * k / rate)
    rows = [f"{1000.0 * i / rate:.3f};{a:.6f}".replace(".", ",") for i, a in zip(k, acc_g, strict=True)]
    daq = tmp_path / "daq.csv"
    daq.write_text("Zeit;Sitz_z\n[ms];[g]\n" + "\n".join(rows) + "\n", encoding="utf-8")
    good = tmp_path / "daq.yaml"
    good.write_text(yaml.safe_dump({"time": {"column": "Zeit", "unit": "ms", "start": "2025-06-14T10:00:00Z"},
                                    "topics": {"/imu/seat": {"column": "Sitz_z", "unit": "g"}}}))
    bag = tmp_path / "bag"
    assert main(["import", str(daq), "--mapping", str(good), "--out", str(bag), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "a units row under the header (Zeit: ms, Sitz_z: g)" in out and "decimal commas (delimiter ';')" in out
    s = load_bag(bag).streams[T.IMU_SEAT]
    assert s.t.size == n
    np.testing.assert_allclose(s.t - 1749895200.0, k / rate, atol=1e-6)
    np.testing.assert_allclose(s.v, G * np.round(acc_g, 6), rtol=1e-12)
    for mapping, said in (({"time": {"column": "Zeit", "unit": "ms"}, "topics": {"/imu/seat": {"column": "Sitz_z"}}},
                           "column 'Sitz_z' is in g by the file, the mapping says m/s^2"),
                          ({"time": {"column": "Zeit", "unit": "s"}, "topics": {"/imu/seat": {"column": "Sitz_z",
                                                                                              "unit": "g"}}},
                           "time column 'Zeit' is in ms by the file, the mapping says s")):
        m = tmp_path / "m.yaml"
        m.write_text(yaml.safe_dump(mapping))
        refused = tmp_path / "refused"
        assert main(["import", str(daq), "--mapping", str(m), "--out", str(refused), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert said in err and len(err.strip().splitlines()) == 1, err
        assert not refused.exists()


def test_a_date_time_column_is_the_clock(tmp_path, capsys):
    """100 000 rows at 400 Hz stamped '2025-06-14 10:00:00.000000' (UTC, as a DAQ writes its clock)."""
    n, rate = 100_000, 400.0
    t0 = np.datetime64("2025-06-14T10:00:00.000000")
    stamps = t0 + (np.arange(n) * 2500).astype("timedelta64[us]")
    cells = np.datetime_as_string(stamps, unit="us")
    f = tmp_path / "clock.csv"
    f.write_text("timestamp,seat\n" + "\n".join(f"{c.replace('T', ' ')},{9.8 + 0.1 * (i % 7)}"
                                                for i, c in enumerate(cells)) + "\n")
    m = tmp_path / "m.yaml"
    m.write_text(yaml.safe_dump({"time": {"column": "timestamp"}, "topics": {"/imu/seat": {"column": "seat"}}}))
    bag = tmp_path / "bag"
    assert main(["import", str(f), "--mapping", str(m), "--out", str(bag), "--quiet"]) == 0
    assert "date-time column timestamp" in capsys.readouterr().out
    s = load_bag(bag).streams[T.IMU_SEAT]
    assert s.t.size == n
    np.testing.assert_allclose(s.t - 1749895200.0, np.arange(n) / rate, atol=1e-6)
    # a time unit given for date-times is refused
    m.write_text(yaml.safe_dump({"time": {"column": "timestamp", "unit": "ms"},
                                 "topics": {"/imu/seat": {"column": "seat"}}}))
    assert main(["import", str(f), "--mapping", str(m), "--out", str(tmp_path / "b2"), "--quiet"]) == 2
    assert "holds date-times; expected no time.unit" in capsys.readouterr().err


def test_exported_tables_carry_units_and_need_no_reshaping(tmp_path):
    """The IMU table without its covariances and zeros, units and quantities in export.json (and in the
    names on request), time from the start beside epoch, and a node's spectrum as a long table (one row per
    stamp and bin) whose rows are what the message's layout names."""
    from moto_vib_ros.recording.bagio import TYPESTORE, BagRecorder

    from support.messages import serialize

    out = tmp_path / "tables"
    assert main(["export", str(NATIVE), "--out", str(out), "--quiet"]) == 0
    meta = json.loads((out / "export.json").read_text())
    seat = pd.read_csv(out / "imu_seat.csv")
    assert list(seat.columns) == ["stamp_s", "time_s", "linear_acceleration.z"]  # the contract's one axis
    t0 = min(s.t[0] for s in load_bag(NATIVE).streams.values())
    np.testing.assert_allclose(seat["time_s"], seat["stamp_s"] - t0, atol=1e-9)
    info = meta["topics"][T.IMU_SEAT]
    assert info["units"]["linear_acceleration.z"] == "m/s^2" and "gravity included" in info["quantity"]
    assert meta["topics"][T.SEAT_FORCE]["units"]["wrench.force.z"] == "N"
    assert meta["topics"][T.ROAD_FRONT]["units"]["point.z"] == "m"
    named = tmp_path / "named"
    assert main(["export", str(NATIVE), "--out", str(named), "--quiet", "--units-in-names"]) == 0
    assert "wrench.force.z [N]" in pd.read_csv(named / "seat_force.csv").columns
    every = tmp_path / "every"
    assert main(["export", str(NATIVE), "--out", str(every), "--quiet", "--all-fields"]) == 0
    assert len(pd.read_csv(every / "imu_seat.csv").columns) == 2 + 4 + 9 + 3 + 9 + 3 + 9  # the message's 37
    # a spectrum as the node records it: Float64MultiArray, rows freq/mag/phase/coherence over the bins
    bag = tmp_path / "spectra"
    msgtype = "std_msgs/msg/Float64MultiArray"
    cls, dim = TYPESTORE.types[msgtype], TYPESTORE.types["std_msgs/msg/MultiArrayDimension"]
    layout = TYPESTORE.types["std_msgs/msg/MultiArrayLayout"]
    rec = BagRecorder(bag)
    rec.add_topic(T.SPECTRUM_TOPICS[("am", "measured")], msgtype)
    f = np.array([1.0, 2.0, 4.0])
    for k in range(2):
        rows = np.concatenate([f, 70.0 + k + f, -10.0 * f, np.full(3, 0.9)])
        msg = cls(layout=layout(dim=[dim(label="rows:freq_hz,magnitude,phase_deg,coherence", size=4, stride=12),
                                     dim(label="bins", size=3, stride=3)], data_offset=0), data=rows)
        rec.write(T.SPECTRUM_TOPICS[("am", "measured")], 1_750_000_000_000_000_000 + k * 10**9, serialize(msg, msgtype))
    rec.close()
    sp_out = tmp_path / "sp"
    assert main(["export", str(bag), "--out", str(sp_out), "--quiet"]) == 0
    am = pd.read_csv(sp_out / "moto_vib_am_measured.csv")
    assert list(am.columns) == ["stamp_s", "time_s", "bin", "freq_hz", "magnitude", "phase_deg", "coherence"]
    assert len(am) == 6 and list(am["freq_hz"]) == [1.0, 2.0, 4.0] * 2
    assert list(am["magnitude"]) == [71.0, 72.0, 74.0, 72.0, 73.0, 75.0] and list(am["time_s"]) == [0.0] * 3 + [1.0] * 3
    units = json.loads((sp_out / "export.json").read_text())["topics"][T.SPECTRUM_TOPICS[("am", "measured")]]["units"]
    assert units["magnitude"] == "kg" and units["freq_hz"] == "Hz" and units["phase_deg"] == "deg"
