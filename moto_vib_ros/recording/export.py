"""``moto-vib export BAG --out DIR``: every topic of a bag as a table a lab's own tools read.

One file per topic, ``<topic with / as _>.csv`` (or ``.parquet`` with ``--format parquet``, pyarrow):
``stamp_s`` (``header.stamp`` in seconds since the epoch, the log time for a message without a header),
``time_s`` (seconds since the bag's first stamp), then every numeric field of the message flattened with
dots (``linear_acceleration.z``, ``wrench.force.z``). Covariances, an orientation the IMU says it does
not give (covariance -1) and fields that are zero throughout are left out unless ``--all-fields``. A
spectrum (``Float64MultiArray`` whose first dimension is labelled ``rows:freq_hz,magnitude,...``) is a
long table, one row per stamp and bin. No comment lines: a plain ``pandas.read_csv`` reads them. Each
column's unit and each topic's quantity (specific force with gravity, or the dynamic part) are in the
sidecar ``export.json``, and in the column names with ``--units-in-names`` (``wrench.force.z [N]``);
provenance (bag, message types, counts, topics left out because they carry no numbers, e.g.
``/diagnostics``) too.
"""

from __future__ import annotations

import hashlib
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.outputs import json_text, new_folder
from moto_vib_ros.recording.bagio import BagError, deserialize, read_raw
from moto_vib_ros.recording.cdr import DOUBLES, decode_doubles

# The contract's units by message type and field path (the first prefix that matches).
FIELD_UNITS: dict[str, tuple[tuple[str, str], ...]] = {
    "sensor_msgs/msg/Imu": (("linear_acceleration", "m/s^2"), ("angular_velocity", "rad/s"), ("orientation", "1")),
    "geometry_msgs/msg/AccelStamped": (("accel.linear", "m/s^2"), ("accel.angular", "rad/s^2")),
    "geometry_msgs/msg/WrenchStamped": (("wrench.force", "N"), ("wrench.torque", "N m")),
    "geometry_msgs/msg/PointStamped": (("point", "m"),),
    "geometry_msgs/msg/TwistStamped": (("twist.linear", "m/s"), ("twist.angular", "rad/s")),
}
TOPIC_UNITS: dict[str, tuple[tuple[str, str], ...]] = {  # topics whose message type does not say the unit
    T.RESID_NRMSE: (("vector", "1"),),
    **{t: (("vector.x", "m/s^2"), ("vector.y", "m/s^2"), ("vector.z", "m/s^1.75")) for t in T.EXPOSURE_TOPICS.values()},
    **{t: (("vector", "1" if k[0] == "sth" else "kg"),) for k, t in T.BAND_TOPICS.items()},
    **{t: (("point.x", "Hz"), ("point.y", "1" if k[0] == "sth" else "kg"), ("point.z", "1"))
       for k, t in T.SUMMARY_TOPICS.items()},
    **{t: (("freq_hz", "Hz"), ("magnitude", "1" if k[0] == "sth" else "kg"), ("phase_deg", "deg"),
           ("coherence", "1"), ("bin", "1")) for k, t in T.SPECTRUM_TOPICS.items()},
}
DYNAMIC = "dynamic part (running mean removed: gravity and the rider's weight out)"
QUANTITY = {
    **{t: "specific force, gravity included (+9.81 m/s^2 at rest, z up)" for t, m in T.INPUT_TYPES.items()
       if m == "sensor_msgs/msg/Imu"},
    T.SEAT_FORCE: "force on the seat pad, the rider's weight included",
    T.ROAD_FRONT: "road displacement under the front tyre", T.ROAD_REAR: "road displacement under the rear tyre",
    T.SPEED: "forward speed",
    **{t: f"prediction, {DYNAMIC}" for t in (T.PRED_SEAT_ACCEL, T.PRED_HEAD_ACCEL, T.PRED_SEAT_FORCE)},
    **{t: f"measured - predicted, {DYNAMIC}" for t in (T.RESID_SEAT_ACCEL, T.RESID_HEAD_ACCEL, T.RESID_SEAT_FORCE)},
    **{t: f"measured, {DYNAMIC}" for t in (T.MEAS_SEAT_ACCEL, T.MEAS_HEAD_ACCEL, T.MEAS_SEAT_FORCE)},
    T.RESID_NRMSE: "running NRMSE of seat (x), head (y), force (z)",
    **{t: "ISO 2631-1 Wk: running 1 s r.m.s. (x), A(8) so far (y), VDV so far (z)" for t in T.EXPOSURE_TOPICS.values()},
    **{t: f"{k[0].upper()} of the {k[1]} side, one row per stamp and frequency bin"
       for k, t in T.SPECTRUM_TOPICS.items()},
}
ROWS_LABEL = "rows:"  # a MultiArray whose first dimension names its rows (the node's spectra)


def _flatten(msg: Any, prefix: str = "") -> list[tuple[str, float]]:
    """Numeric leaves of a rosbags message, named by their dotted path (strings and the header left out)."""
    out: list[tuple[str, float]] = []
    fields = getattr(msg, "__dataclass_fields__", None)
    if fields is None:
        return out
    for name in fields:
        if name == "header" and not prefix:
            continue
        value = getattr(msg, name)
        path = f"{prefix}{name}"
        if isinstance(value, bool):
            out.append((path, float(value)))
        elif isinstance(value, (int, float, np.integer, np.floating)):
            out.append((path, float(value)))
        elif isinstance(value, np.ndarray) and value.dtype.kind in "fiub":
            out += [(f"{path}.{i}", float(x)) for i, x in enumerate(value.ravel())]
        elif hasattr(value, "__dataclass_fields__"):
            out += _flatten(value, path + ".")
    return out


def _stamp(msg: Any, log_ns: int) -> float:
    header = getattr(msg, "header", None)
    if header is not None and hasattr(header, "stamp"):
        return header.stamp.sec + header.stamp.nanosec * 1e-9
    return log_ns * 1e-9


def unit_of(topic: str, msgtype: str, column: str) -> str | None:
    """The unit of ``column`` of a table of ``topic`` (None where the contract does not say)."""
    if column in ("stamp_s", "time_s"):
        return "s"
    for prefix, unit in (*TOPIC_UNITS.get(topic, ()), *FIELD_UNITS.get(msgtype, ())):
        if column == prefix or column.startswith(prefix + "."):
            return unit
    return None


def _long_rows(msg: Any) -> tuple[list[str], np.ndarray] | None:
    """``(row names, (bins, rows) values)`` of a MultiArray whose first dimension names its rows, else None."""
    dims = getattr(getattr(msg, "layout", None), "dim", None)
    if not dims or len(dims) != 2 or not str(dims[0].label).startswith(ROWS_LABEL):
        return None
    names = str(dims[0].label)[len(ROWS_LABEL):].split(",")
    data = np.asarray(msg.data, float)
    if len(names) != dims[0].size or data.size != dims[0].size * dims[1].size:
        return None
    return names, data.reshape(dims[0].size, dims[1].size).T


def _useful(topic_cols: list[str], data: np.ndarray) -> list[int]:
    """The columns a lab needs: no covariances, no orientation the IMU says it does not give, none zero
    throughout (the stamps always)."""
    keep = [0]
    no_orientation = ("orientation_covariance.0" in topic_cols
                      and np.all(data[:, topic_cols.index("orientation_covariance.0")] == -1.0))
    for i, c in enumerate(topic_cols[1:], 1):
        if "covariance" in c or (no_orientation and c.startswith("orientation.")) or not np.any(data[:, i]):
            continue
        keep.append(i)
    return keep


def topic_tables(bag: str | Path) -> tuple[dict[str, tuple[str, list[str], np.ndarray]], dict[str, str]]:
    """``{topic: (msgtype, columns, rows)}`` of the numeric topics, and ``{topic: reason}`` of the others
    (every field; a spectrum as one row per stamp and bin)."""
    columns: dict[str, list[str]] = {}
    rows: dict[str, list[list[float]]] = {}
    types: dict[str, str] = {}
    skipped: dict[str, str] = {}
    fixed: dict[str, tuple[list[bytes], list[int]]] = {}  # header + float64 topics: decoded together at the end
    seen: dict[str, None] = {}  # every topic in the order it first appears
    for topic, msgtype, log_ns, data in read_raw(bag):  # read_raw shows the bag-reading bar
        seen.setdefault(topic, None)
        if topic in skipped:
            continue
        if msgtype in DOUBLES:
            datas, logs = fixed.setdefault(topic, ([], []))
            datas.append(data)
            logs.append(log_ns)
            types[topic] = msgtype
            continue
        try:
            msg = deserialize(data, msgtype)
        except Exception:  # noqa: BLE001 - a message its type support cannot decode is skipped, and said so
            skipped[topic] = "a message could not be decoded"
            continue
        long = _long_rows(msg)
        if long is not None:
            names = ["stamp_s", "bin", *long[0]]
            if topic not in columns:
                columns[topic], rows[topic], types[topic] = names, [], msgtype
            elif names != columns[topic]:
                skipped[topic] = "its messages have different fields"
                continue
            stamp = _stamp(msg, log_ns)
            rows[topic] += [[stamp, float(b), *v] for b, v in enumerate(long[1].tolist())]
            continue
        flat = _flatten(msg)
        names = ["stamp_s", *(k for k, _ in flat)]
        if len(names) == 1:
            skipped[topic] = f"{msgtype} carries no numeric fields"
            continue
        if topic not in columns:
            columns[topic], rows[topic], types[topic] = names, [], msgtype
        elif names != columns[topic]:  # e.g. a spectrum whose number of bins changed
            skipped[topic] = "its messages have different fields"
            continue
        rows[topic].append([_stamp(msg, log_ns), *(v for _, v in flat)])
    tables = {t: (types[t], columns[t], np.array(rows[t])) for t in columns if t not in skipped}
    for topic, (datas, logs) in fixed.items():
        table = _fixed_table(types[topic], datas, logs)
        if isinstance(table, str):
            skipped[topic] = table
        else:
            tables[topic] = (types[topic], *table)
    return {t: tables[t] for t in seen if t in tables}, skipped


def _fixed_table(msgtype: str, datas: list[bytes], logs: list[int]) -> tuple[list[str], np.ndarray] | str:
    """``(columns, rows)`` of a header + float64 topic, as :func:`_flatten` of each message gives them (its
    fields read as arrays, :func:`~moto_vib_ros.recording.cdr.decode_doubles`), or why it is left out."""
    stamps, values, ok = decode_doubles(msgtype, datas)
    names: list[str] | None = None
    for i in [*np.flatnonzero(~ok)[:1], *np.flatnonzero(ok)[:1], *np.flatnonzero(~ok)[1:]]:
        try:
            msg = deserialize(datas[i], msgtype)
        except Exception:  # noqa: BLE001 - as a message decoded one by one: the topic is left out, and said so
            return "a message could not be decoded"
        flat = _flatten(msg)
        if names is None:
            names = [k for k, _ in flat]
            if len(names) != values.shape[1]:
                return f"{msgtype} is not {values.shape[1]} float64 fields after its header"
        if not ok[i]:
            stamps[i], values[i] = _stamp(msg, logs[i]), [v for _, v in flat]
    assert names is not None
    return ["stamp_s", *names], np.column_stack([stamps, values])


def file_name(topic: str) -> str:
    """The readable file stem of a topic (``/imu/seat`` -> ``imu_seat``); :func:`file_names` makes a
    bag's stems distinct."""
    return topic.strip("/").replace("/", "_") or "root"


def file_names(topics: list[str]) -> dict[str, str]:
    """One distinct file stem per topic. Topics whose readable stems collide (``/a/b`` and ``/a_b``)
    each get a suffix from a hash of the topic name, so no table overwrites another."""
    stems = {t: file_name(t) for t in topics}
    counts = Counter(stems.values())
    return {t: s if counts[s] == 1 else f"{s}-{hashlib.sha1(t.encode()).hexdigest()[:8]}" for t, s in stems.items()}


def export_bag(bag: str | Path, out: str | Path, fmt: str = "csv", all_fields: bool = False,
               units_in_names: bool = False) -> dict[str, Any]:
    """Write one table per topic into the new folder ``out`` and ``export.json``; returns the latter.
    ``all_fields``: covariances and fields zero throughout too; ``units_in_names``: ``name [unit]`` columns."""
    if fmt not in ("csv", "parquet"):
        raise MotoVibError(f"--format: got {fmt!r}, expected csv or parquet")
    if fmt == "parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise MotoVibError("--format parquet needs pyarrow: pip install 'moto_vib_ros[data]' (or pyarrow)"
                               ) from None
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise MotoVibError(f"{out}: exists and is not empty; expected a new folder (nothing was overwritten)")
    tables, skipped = topic_tables(bag)
    if not tables:
        raise BagError(f"{bag}: no topic with numeric fields to export")
    stems = file_names(list(tables))
    t0 = min(float(d[:, 0].min()) for _, _, d in tables.values())
    files = {}
    with new_folder(out) as stage:
        for topic, (msgtype, every, table) in tables.items():
            keep = list(range(len(every))) if all_fields else _useful(every, table)
            names = ["stamp_s", "time_s", *(every[i] for i in keep[1:])]
            data = np.column_stack([table[:, 0], table[:, 0] - t0, table[:, keep[1:]]])
            units = {c: unit_of(topic, msgtype, c) for c in names}
            cols = [f"{c} [{u}]" if u else c for c, u in units.items()] if units_in_names else names
            path = stage / f"{stems[topic]}.{fmt}"
            if fmt == "csv":
                np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")
            else:
                pq.write_table(pa.table({c: data[:, i] for i, c in enumerate(cols)}), path)
            files[topic] = {"file": path.name, "msgtype": msgtype, "rows": int(data.shape[0]), "columns": cols,
                            "units": units, "quantity": QUANTITY.get(topic)}
        meta = {"bag": str(bag), "format": fmt, "topics": files, "skipped": skipped,
                "stamp_s": "header.stamp in seconds since the epoch (log time for messages without a header)",
                "time_s": f"seconds since the bag's first stamp, {t0!r} s"}
        (stage / "export.json").write_text(json_text(meta))
    return meta
