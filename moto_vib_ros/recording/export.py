"""``moto-vib export BAG --out DIR``: every topic of a bag as a table a lab's own tools read.

One file per topic, ``<topic with / as _>.csv`` (or ``.parquet`` with ``--format parquet``, pyarrow):
first column ``stamp_s`` (``header.stamp`` in seconds, the log time for a message without a header),
then every numeric field of the message flattened with dots (``linear_acceleration.z``,
``wrench.force.z``; arrays as ``data.0``, ``data.1``, ...). No comment lines: a plain
``pandas.read_csv`` reads them. Provenance (bag, message types, counts, topics left out because they
carry no numbers, e.g. ``/diagnostics``) goes to the sidecar ``export.json``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from moto_vib_ros.recording.bagio import BagError, deserialize, read_raw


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


def topic_tables(bag: str | Path) -> tuple[dict[str, tuple[str, list[str], np.ndarray]], dict[str, str]]:
    """``{topic: (msgtype, columns, rows)}`` of the numeric topics, and ``{topic: reason}`` of the others."""
    columns: dict[str, list[str]] = {}
    rows: dict[str, list[list[float]]] = {}
    types: dict[str, str] = {}
    skipped: dict[str, str] = {}
    for topic, msgtype, log_ns, data in read_raw(bag):  # read_raw shows the bag-reading bar
        if topic in skipped:
            continue
        try:
            msg = deserialize(data, msgtype)
        except Exception:  # noqa: BLE001 - a message its type support cannot decode is skipped, and said so
            skipped[topic] = "a message could not be decoded"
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
    return tables, skipped


def file_name(topic: str) -> str:
    return topic.strip("/").replace("/", "_") or "root"


def export_bag(bag: str | Path, out: str | Path, fmt: str = "csv") -> dict[str, Any]:
    """Write one table per topic into the new folder ``out`` and ``export.json``; returns the latter."""
    if fmt not in ("csv", "parquet"):
        raise ValueError(f"--format: got {fmt!r}, expected csv or parquet")
    if fmt == "parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise ValueError("--format parquet needs pyarrow: pip install 'moto_vib_ros[data]' (or pyarrow)") from None
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise ValueError(f"{out}: exists and is not empty; expected a new folder (nothing was overwritten)")
    tables, skipped = topic_tables(bag)
    if not tables:
        raise BagError(f"{bag}: no topic with numeric fields to export")
    out.mkdir(parents=True, exist_ok=True)
    files = {}
    for topic, (msgtype, cols, data) in tables.items():
        path = out / f"{file_name(topic)}.{fmt}"
        if fmt == "csv":
            np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")
        else:
            pq.write_table(pa.table({c: data[:, i] for i, c in enumerate(cols)}), path)
        files[topic] = {"file": path.name, "msgtype": msgtype, "rows": int(data.shape[0]), "columns": cols}
    meta = {"bag": str(bag), "format": fmt, "topics": files, "skipped": skipped,
            "stamp_s": "header.stamp in seconds since the epoch (log time for messages without a header)"}
    (out / "export.json").write_text(json.dumps(meta, indent=2))
    return meta
