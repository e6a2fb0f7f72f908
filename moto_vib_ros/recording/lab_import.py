"""``moto-vib import FILE... --mapping MAP.yaml --out BAG``: a lab's own logger files into a bag on the
topic contract, which every command then treats exactly like a recorded one.

The mapping (YAML, validated strictly: an unknown key, column or unit is refused naming it)::

    time: {column: time_ms, unit: ms}        # s | ms | us | ns; or {rate_hz: 500}; optional start: ISO 8601
                                             # (left out: the file's own timing, a TDMS waveform's)
    csv: {delimiter: ';', decimal: ',', units_row: true, skip_rows: 3, comment: '#'}  # optional; each key
                                             # left out is read off the file (and what was read is said)
    topics:
      /road/front: {column: road_front_mm, unit: mm}                     # m | mm
      /imu/seat: {column: seat_az_g, unit: g, gravity_included: true}    # m/s^2 | g; optional scale, sign
      /imu/head: {column: helmet_az_g, unit: g, gravity_included: true}
      /seat/force: {column: pad_force_N, unit: N}                        # N | kN
      /vehicle/speed: {column: speed_kmh, unit: km/h}                    # m/s | km/h

Values are converted to the contract's SI units: IMUs carry specific force (+9.81 m/s^2 at rest), so a
column without gravity (``gravity_included: false``) has it added; ``scale`` multiplies and ``sign``
(+1/-1) flips an axis mounted upside down. Several files (one per logger, each with its own time column
and rate) merge into one bag: one mapping per file (``--mapping`` repeated), or one mapping whose columns
are looked up in every file. A cell that is empty or not finite is left out of its stream and counted
in the bag's metadata; a row that cannot be parsed, or a time that does not increase, is an error
naming the file and line.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.model import STANDARD_GRAVITY  # the g of a logger's "g" unit
from moto_vib_ros.model.keys import YamlLimitError, did_you_mean, load_yaml_limited, short, unknown_key
from moto_vib_ros.progress import LazyBar
from moto_vib_ros.recording.contract_bag import write_contract_bag
from moto_vib_ros.recording.lab_csv import CsvOptions
from moto_vib_ros.recording.lab_formats import LabFileError, Table, read_table

STAMP_MAX_S = 2.0**31  # builtin_interfaces/Time.sec is an int32

TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
UNITS: dict[str, dict[str, float]] = {  # factor to the contract's SI unit, per message type of the topic
    "geometry_msgs/msg/PointStamped": {"m": 1.0, "mm": 1e-3},
    "sensor_msgs/msg/Imu": {"m/s^2": 1.0, "g": STANDARD_GRAVITY},
    "geometry_msgs/msg/WrenchStamped": {"N": 1.0, "kN": 1e3},
    "geometry_msgs/msg/TwistStamped": {"m/s": 1.0, "km/h": 1.0 / 3.6},
}
DEFAULT_START = "2000-01-01T00:00:00Z"  # time 0 of a relative time column when the mapping names no start
TIME_KEYS = ("column", "unit", "rate_hz", "start")
# how loggers write the units the mapping names, for the check against a file's own units row or header
UNIT_SPELLINGS = {"m/s²": "m/s^2", "m/s2": "m/s^2", "m s^-2": "m/s^2", "ms^-2": "m/s^2", "m/s/s": "m/s^2",
                  "sec": "s", "msec": "ms", "µs": "us", "μs": "us", "kmh": "km/h", "kph": "km/h", "m/sec": "m/s"}
TOPIC_KEYS = ("column", "unit", "gravity_included", "scale", "sign")
CSV_KEYS = ("delimiter", "decimal", "units_row", "skip_rows", "comment")


class LabImportError(MotoVibError):
    """A lab file or mapping that cannot be imported, naming the file, line, column or key."""


@dataclass(frozen=True)
class TopicMapping:
    topic: str
    column: str
    factor: float  # unit, scale and sign
    add_gravity: bool
    unit: str = ""  # as the mapping names it


@dataclass(frozen=True)
class LoggerMapping:
    """A validated mapping: how to read one logger file."""

    source: str
    time_column: str | None
    time_factor: float
    rate_hz: float | None
    start_s: float | None
    topics: tuple[TopicMapping, ...]
    csv: CsvOptions | None = None  # how its CSV is written, where the mapping says


@dataclass
class ImportReport:
    """What was written: samples per topic, samples left out (non-finite) per topic, the files read."""

    bag: str
    files: list[str]
    samples: dict[str, int] = field(default_factory=dict)
    skipped_non_finite: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)  # what was detected of each file's layout


def _fail(source: str, where: str, msg: str) -> LabImportError:
    return LabImportError(f"{source}: field '{where}': {short(msg, 300, raw=True)}")


def _check_keys(source: str, where: str, data: Any, known: Sequence[str]) -> Mapping[str, Any]:
    if not isinstance(data, Mapping):
        raise _fail(source, where, f"got {short(data)}, expected a mapping")
    key = unknown_key(data, known)
    if key is not None:
        raise _fail(source, f"{where}.{key}" if where else str(key),
                    f"unknown key{did_you_mean(key, known)}; expected only {', '.join(known)}")
    return data


def _number(source: str, where: str, value: Any, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise _fail(source, where, f"got {value!r}, expected a finite number")
    if positive and value <= 0:
        raise _fail(source, where, f"got {value!r}, expected a number > 0")
    return float(value)


def parse_start(source: str, text: Any) -> float:
    """ISO 8601 date and time -> seconds since the epoch (UTC when no offset is given)."""
    if not isinstance(text, str):
        raise _fail(source, "time.start", f"got {text!r}, expected an ISO 8601 date and time")
    try:
        dt = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise _fail(source, "time.start", f"got {text!r}, expected an ISO 8601 date and time such as "
                    "2025-06-01T10:00:00Z") from None
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=timezone.utc)
    return dt.timestamp()


def mapping_from_dict(data: Any, source: str = "<mapping>") -> LoggerMapping:
    """Validate a parsed mapping; raises :class:`LabImportError` naming the key at fault."""
    data = _check_keys(source, "", data, ("time", "topics", "csv"))
    if "topics" not in data:
        raise LabImportError(f"{source}: expected the key 'topics' (and 'time', unless the file times its samples)")
    tm = _check_keys(source, "time", data.get("time", {}), TIME_KEYS)
    column, rate = tm.get("column"), tm.get("rate_hz")
    if column is not None and rate is not None:
        raise _fail(source, "time", "expected either 'column' (with 'unit') or 'rate_hz', not both")
    factor, rate_hz = 1.0, None
    if column is not None:
        if not isinstance(column, str):
            raise _fail(source, "time.column", f"got {column!r}, expected a column name")
        unit = tm.get("unit", "s")
        if not isinstance(unit, str) or unit not in TIME_UNITS:
            raise _fail(source, "time.unit", f"got {unit!r}{did_you_mean(unit, TIME_UNITS)}, expected one of "
                        f"{', '.join(TIME_UNITS)}")
        factor = TIME_UNITS[unit]
    elif rate is not None:
        rate_hz = _number(source, "time.rate_hz", rate, positive=True)
    start = parse_start(source, tm["start"]) if "start" in tm else None
    topics = _check_keys(source, "topics", data["topics"], list(T.INPUT_TYPES))
    if not topics:
        raise _fail(source, "topics", "expected at least one topic of the contract")
    out = []
    for topic, raw in topics.items():
        w = f"topics.{topic}"
        spec = _check_keys(source, w, raw, TOPIC_KEYS)
        col = spec.get("column")
        if not isinstance(col, str) or not col:
            raise _fail(source, f"{w}.column", f"got {col!r}, expected a column name")
        units = UNITS[T.INPUT_TYPES[topic]]
        unit = spec.get("unit", next(iter(units)))
        if not isinstance(unit, str) or unit not in units:
            raise _fail(source, f"{w}.unit", f"got {unit!r}{did_you_mean(unit, units)}, expected one of "
                        f"{', '.join(units)}")
        scale = _number(source, f"{w}.scale", spec.get("scale", 1.0))
        sign = spec.get("sign", 1)
        if sign not in (1, -1) or isinstance(sign, bool):
            raise _fail(source, f"{w}.sign", f"got {sign!r}, expected 1 or -1")
        grav = spec.get("gravity_included", True)
        if not isinstance(grav, bool):
            raise _fail(source, f"{w}.gravity_included", f"got {grav!r}, expected true or false")
        if "gravity_included" in spec and T.INPUT_TYPES[topic] != "sensor_msgs/msg/Imu":
            raise _fail(source, f"{w}.gravity_included", "only an IMU topic has gravity in its values")
        out.append(TopicMapping(topic, col, units[unit] * scale * sign, T.INPUT_TYPES[topic] ==
                                "sensor_msgs/msg/Imu" and not grav, unit))
    return LoggerMapping(source, column, factor, rate_hz, start, tuple(out), _csv_options(source, data.get("csv")))


def _csv_options(source: str, raw: Any) -> CsvOptions | None:
    """The mapping's ``csv:`` block: how its CSV is written (each key left out is read off the file)."""
    if raw is None:
        return None
    spec = _check_keys(source, "csv", raw, CSV_KEYS)
    one = {}
    for key in ("delimiter", "comment"):
        v = spec.get(key)
        if v is not None and (not isinstance(v, str) or len(v) != 1 or v in "\r\n\"" or (key == "comment" and
                                                                                      v.isalnum())):
            raise _fail(source, f"csv.{key}", f"got {v!r}, expected one character such as "
                        f"{'; , a tab or a space' if key == 'delimiter' else '#'}")
        one[key] = v
    decimal = spec.get("decimal")
    if decimal is not None and decimal not in (".", ","):
        raise _fail(source, "csv.decimal", f"got {decimal!r}, expected '.' or ','")
    if decimal == "," and one["delimiter"] in (None, ","):
        raise _fail(source, "csv.decimal", "decimal ',' needs a delimiter other than ',' (csv.delimiter, "
                    "such as ';')")
    units_row = spec.get("units_row")
    if units_row is not None and not isinstance(units_row, bool):
        raise _fail(source, "csv.units_row", f"got {units_row!r}, expected true or false")
    skip = spec.get("skip_rows", 0)
    if isinstance(skip, bool) or not isinstance(skip, int) or not 0 <= skip <= 10_000:
        raise _fail(source, "csv.skip_rows", f"got {skip!r}, expected a whole number of lines from 0 to 10000")
    if one["comment"] is not None and one["comment"] == one["delimiter"]:
        raise _fail(source, "csv.comment", "the same character as csv.delimiter; expected another")
    return CsvOptions(one["delimiter"], decimal, units_row, skip, one["comment"])


def load_mapping(path: str | Path) -> LoggerMapping:
    p = Path(path)
    if p.exists() and not p.is_file():
        raise LabImportError(f"{p}: not a regular file (a folder, pipe or device?); expected a mapping YAML")
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise LabImportError(f"{p}: cannot read mapping file ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        data = load_yaml_limited(text, str(p))
    except YamlLimitError as exc:
        raise LabImportError(str(exc)) from None
    return mapping_from_dict(data, str(p))


def _times(table: Table, mapping: LoggerMapping, column: str) -> np.ndarray:
    """Seconds since the epoch of each value of ``column``."""
    n = table.columns[column].size
    step = table.waveform_step_s.get(column)
    if mapping.time_column is None and step is not None:  # a TDMS waveform: its own time base
        if mapping.rate_hz is not None and abs(mapping.rate_hz * step - 1.0) > 1e-6:
            raise LabImportError(f"{table.path}: channel {column!r} is a waveform at {1.0 / step:.6g} Hz "
                                 f"(wf_increment {step:.6g} s), the mapping's time.rate_hz {mapping.rate_hz:g}; "
                                 "expected them to agree (leave rate_hz out to use the file's timing)")
        t = table.own_times[column]
    elif mapping.time_column is None:
        if mapping.rate_hz is None:
            raise LabImportError(f"{table.path}: column {column!r} has no time base of its own (not a TDMS "
                                 "waveform); expected time.column or time.rate_hz in the mapping")
        t = np.arange(n) / mapping.rate_hz
    else:
        if mapping.time_column in table.master_names:  # an MDF channel group's own time base
            t = table.own_times[column] * mapping.time_factor
        elif mapping.time_column in table.date_time_columns:  # date-times: already seconds since the epoch
            if mapping.time_factor != 1.0:
                raise LabImportError(f"{table.path}: column {mapping.time_column!r} holds date-times; expected "
                                     "no time.unit in the mapping (or s)")
            t = table.columns[mapping.time_column]
        else:
            t = table.columns[mapping.time_column] * mapping.time_factor
            if t.size != n:
                raise LabImportError(f"{table.path}: channel {column!r} has {n} samples, the time channel "
                                     f"{mapping.time_column!r} {t.size}; expected one time per sample")
        bad = np.flatnonzero(~np.isfinite(t))
        if bad.size:
            raise LabImportError(f"{table.path}: {table.where(bad[0])}, column {mapping.time_column!r}: "
                                 "empty or not finite; expected a time in every row")
        back = np.flatnonzero(np.diff(t) <= 0)
        if back.size:
            i = back[0] + 1
            raise LabImportError(f"{table.path}: {table.where(i)}: time {t[i]:.9g} s does not increase "
                                 f"({table.where(i - 1)}: {t[i - 1]:.9g} s); expected strictly increasing times")
    if mapping.start_s is not None:
        return mapping.start_s + (t - t[0] if t[0] > 1e8 else t)
    if t[0] > 1e8:  # already seconds since the epoch
        return t
    if table.start_s is not None:  # the file's own clock (MDF header, TDMS waveform start)
        return table.start_s + t
    return parse_start(mapping.source, DEFAULT_START) + t


def import_files(files: Sequence[str | Path], mappings: Sequence[LoggerMapping], out: str | Path,
                 show_progress: bool = False) -> ImportReport:
    """Import logger files into the bag ``out`` (which must not exist). One mapping per file, or one for all."""
    if not files:
        raise LabImportError("expected at least one file to import")
    if len(mappings) not in (1, len(files)):
        raise LabImportError(f"got {len(mappings)} mappings for {len(files)} files; expected one, or one per file")
    out = Path(out)
    if out.exists():
        raise LabImportError(f"{out}: already exists; expected a new bag folder (nothing was overwritten)")
    pairs = [(Path(f), mappings[i if len(mappings) > 1 else 0]) for i, f in enumerate(files)]
    streams: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    report = ImportReport(str(out), [str(f) for f, _ in pairs])
    total = sum(os.path.getsize(f) for f, _ in pairs if f.exists())
    shared = len(pairs) > 1 and len(mappings) == 1  # one mapping for several files: each has some columns
    with LazyBar(show_progress, total=total, unit="B", unit_scale=True, desc="import") as bar:
        for path, mp in pairs:
            topic_cols = [tm.column for tm in mp.topics]
            needed = ([mp.time_column] if mp.time_column else []) + ([] if shared else topic_cols)
            try:
                table = read_table(path, needed, topic_cols if shared else (), bar.update, mp.csv)
            except LabFileError as exc:
                raise LabImportError(str(exc)) from None
            report.notes += [f"{path.name}: {note}" for note in table.notes]
            _check_time_unit(table, mp)
            wanted = [tm for tm in mp.topics if tm.column in table.columns]
            for tm in wanted:
                _check_file_unit(table, tm)
                if tm.topic in streams:
                    raise LabImportError(f"{path}: column {tm.column!r}: {tm.topic} comes from another file too; "
                                       "expected each topic in one file")
                v = table.columns[tm.column] * tm.factor + (STANDARD_GRAVITY if tm.add_gravity else 0.0)
                ok = np.isfinite(v)
                report.skipped_non_finite[tm.topic] = int(np.count_nonzero(~ok))
                if np.count_nonzero(ok) < 2:
                    raise LabImportError(f"{path}: column {tm.column!r}: fewer than 2 finite values; expected a signal")
                t = _times(table, mp, tm.column)
                _check_stamp_range(path, tm.column, t[ok])
                streams[tm.topic] = (t[ok], v[ok])
                report.samples[tm.topic] = int(np.count_nonzero(ok))
    missing = [tm.topic for mp in mappings for tm in mp.topics if tm.topic not in streams]
    if missing:
        raise LabImportError(f"no file has the column for {', '.join(sorted(set(missing)))}")
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.importing-", dir=out.parent))
    try:  # written whole beside ``out`` and renamed into place: a failure leaves no half bag
        write_contract_bag(stage / out.name, streams, {
            "source": "imported by moto-vib import from " + ", ".join(p.name for p, _ in pairs),
            "skipped_non_finite": ", ".join(f"{k}={v}" for k, v in report.skipped_non_finite.items() if v) or "none",
        }, frame_prefix="imported_")
        os.rename(stage / out.name, out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return report


def file_unit(table: Table, column: str) -> str | None:
    """The unit the file itself gives ``column``: its units row, or a bracketed suffix of its name."""
    stated = table.units.get(column)
    if stated is None:
        tail = column.rstrip()
        for a, b in (("[", "]"), ("(", ")")):
            if tail.endswith(b) and a in tail:
                stated = tail[tail.rindex(a) + 1:-1]
                break
    if not stated:
        return None
    stated = stated.strip()
    return UNIT_SPELLINGS.get(stated.lower(), UNIT_SPELLINGS.get(stated, stated))


def _check_file_unit(table: Table, tm: TopicMapping) -> None:
    """A unit the file states that the mapping contradicts is refused (a column in g mapped as m/s^2 gives
    an exposure ~10x low and a body ~10x heavy); a unit the contract does not know is left to the mapping."""
    stated = file_unit(table, tm.column)
    known = UNITS[T.INPUT_TYPES[tm.topic]]
    if stated is not None and stated in known and stated != tm.unit:
        raise LabImportError(f"{table.path}: column {tm.column!r} is in {stated} by the file, the mapping says "
                             f"{tm.unit} for {tm.topic}; expected them to agree (set unit: {stated})")


def _check_time_unit(table: Table, mp: LoggerMapping) -> None:
    col = mp.time_column
    if col is None or col not in table.columns or col in table.date_time_columns:
        return
    stated = file_unit(table, col)
    if stated in TIME_UNITS and TIME_UNITS[stated] != mp.time_factor:
        said = next(u for u, f in TIME_UNITS.items() if f == mp.time_factor)
        raise LabImportError(f"{table.path}: time column {col!r} is in {stated} by the file, the mapping says "
                             f"{said}; expected them to agree (set time.unit: {stated})")


def _check_stamp_range(path: Path, column: str, t: np.ndarray) -> None:
    """A ROS stamp is int32 seconds since the epoch (builtin_interfaces/Time): refuse times it cannot hold."""
    low, high = float(t.min()), float(t.max())
    if low < 0 or high >= STAMP_MAX_S:
        bad = low if low < 0 else high
        when = (f"the year {datetime.fromtimestamp(bad, timezone.utc).year}" if -6.2e10 < bad < 2.5e11
                else "beyond the calendar")
        raise LabImportError(f"{path}: the times of column {column!r}: {bad:.6g} s since the epoch ({when}); "
                             "expected times a ROS stamp holds, 1970 to 2038 (a time in ms or ns declared as s, "
                             "or a 'start' outside those years?)")
