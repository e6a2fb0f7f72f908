"""A lab logger's file as named float columns: CSV (any delimiter, :mod:`.lab_csv`), TDMS (npTDMS), MDF 3/4
(asammdf), and Parquet, Feather and HDF5 tables (:mod:`.lab_tables`).

Every reader returns a :class:`Table`; ``moto-vib import`` needs nothing else of the file. TDMS channels
are named by their channel name, or ``group/channel`` when two groups share a name; a waveform channel
(LabVIEW's ``wf_increment``, ``wf_start_time``, ``wf_start_offset``) brings its own time base. An MDF file keeps a
time base (master channel) per channel group: a mapping whose ``time.column`` names the master (usually
``time``) gives every channel the time stamps of its own group, so one mapping can take channels logged
at different rates; the file's start time is the clock unless the mapping names a ``start``.
"""

from __future__ import annotations

import gc
import logging
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import timezone
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.model.keys import did_you_mean

if TYPE_CHECKING:
    from moto_vib_ros.recording.lab_csv import CsvOptions

CSV_SUFFIXES = (".csv", ".txt", ".tsv", ".dat")
TDMS_SUFFIXES = (".tdms",)
MDF_SUFFIXES = (".mf4", ".mdf", ".dat4", ".mf3")
TABLE_SUFFIXES = (".parquet", ".pq", ".feather", ".arrow", ".h5", ".hdf5", ".hdf")  # lab_tables


class LabFileError(MotoVibError):
    """A logger file that cannot be read, naming the file, line (or sample) and column."""


@dataclass
class Table:
    """The wanted columns of one logger file.

    ``columns`` holds each column as floats (NaN where a cell is empty); ``rows`` the file line (CSV) or
    sample index (TDMS, MDF) of each value, for error messages; ``own_times`` the time stamps in seconds
    of columns that carry their own (MDF channel groups), and ``start_s`` the file's clock at time 0.
    """

    path: str
    header: list[str]
    columns: dict[str, np.ndarray]
    rows: np.ndarray
    row_word: str = "line"
    own_times: dict[str, np.ndarray] = field(default_factory=dict)
    start_s: float | None = None
    master_names: tuple[str, ...] = ()
    waveform_step_s: dict[str, float] = field(default_factory=dict)  # TDMS waveform channels' sample step
    units: dict[str, str] = field(default_factory=dict)  # a column's unit as the file states it (a units row)
    date_time_columns: tuple[str, ...] = ()  # columns of date-times, as seconds since the epoch (UTC)
    notes: tuple[str, ...] = ()  # what was detected of the file's layout, said to the user

    def where(self, i: int) -> str:
        return f"{self.row_word} {int(self.rows[i])}"


def file_kind(path: Path) -> str:
    suffix = path.suffix.lower()
    for kind, suffixes in (("csv", CSV_SUFFIXES), ("tdms", TDMS_SUFFIXES), ("mdf", MDF_SUFFIXES),
                           ("table", TABLE_SUFFIXES)):
        if suffix in suffixes:
            return kind
    raise LabFileError(f"{path}: unknown file type {path.suffix!r}; expected a CSV ({', '.join(CSV_SUFFIXES)}), "
                       f"a TDMS ({', '.join(TDMS_SUFFIXES)}), an MDF file ({', '.join(MDF_SUFFIXES)}) or a "
                       f"Parquet, Feather or HDF5 table ({', '.join(TABLE_SUFFIXES)})")


def read_table(path: str | Path, needed: Sequence[str], optional: Sequence[str] = (),
               progress: Callable[[int], None] | None = None, csv_options: CsvOptions | None = None) -> Table:
    """The ``needed`` columns of a logger file and those of ``optional`` it has (by file type); a CSV as
    ``csv_options`` say it is written."""
    p = Path(path)
    kind = file_kind(p)
    if p.exists() and not p.is_file():
        raise LabFileError(f"{p}: not a regular file (a folder, pipe or device?); expected a logger file to import")
    if not p.is_file():
        raise LabFileError(f"{p}: no such file; expected a logger file to import")
    if kind == "csv":
        from moto_vib_ros.recording.lab_csv import read_csv

        return read_csv(p, needed, optional, progress, csv_options)
    if kind == "table":
        from moto_vib_ros.recording.lab_tables import read_columnar

        table = read_columnar(p, needed, optional)
    else:
        table = (read_tdms if kind == "tdms" else read_mdf)(p, needed, optional)
    if progress is not None:
        progress(p.stat().st_size)
    return table


def _missing(p: Path, name: str, header: Sequence[str], what: str) -> LabFileError:
    if not [h for h in header if h]:
        return LabFileError(f"{p}: no {what}s at all (an empty file?); expected a header naming the {what}s, "
                            f"{name!r} among them")
    listed = ", ".join(header[:40]) + (" ..." if len(header) > 40 else "")
    return LabFileError(f"{p}: no {what} {name!r}{did_you_mean(name, header)}; the file has {listed}")


def _pick(p: Path, header: Sequence[str], needed: Sequence[str], optional: Sequence[str], what: str) -> list[str]:
    for name in needed:
        if name not in header:
            raise _missing(p, name, header, what)
    for name in [*needed, *optional]:
        if header.count(name) > 1:
            where = ", ".join(str(i + 1) for i, h in enumerate(header) if h == name)
            raise LabFileError(f"{p}: {what} {name!r} appears {header.count(name)} times (positions {where}); "
                               f"expected each {what} name once")
    return list(dict.fromkeys([*needed, *(n for n in optional if n in header)]))


def _as_float(p: Path, name: str, values: Any) -> np.ndarray:
    arr = np.asarray(values)
    if arr.dtype.kind not in "fiub":
        raise LabFileError(f"{p}: channel {name!r} holds {arr.dtype} values; expected numbers")
    return arr.astype(float).ravel()


def read_tdms(p: Path, needed: Sequence[str], optional: Sequence[str] = (),
              progress: Callable[[int], None] | None = None) -> Table:
    """A TDMS file (NI LabVIEW, DIAdem): channels by name, or ``group/channel`` when names repeat."""
    try:
        from nptdms import TdmsFile
    except ImportError:
        raise LabFileError(f"{p}: reading TDMS needs npTDMS: pip install -e '.[lab]'") from None
    _quiet("nptdms")  # its warnings on a damaged file would repeat our one line
    try:
        tdms = TdmsFile.read(str(p))
        channels = [(g.name, c) for g in tdms.groups() for c in g.channels()]
    except Exception as exc:  # noqa: BLE001 - npTDMS raises ValueError, KeyError, struct.error ... on a damaged file
        raise LabFileError(f"{p}: not a readable TDMS file ({type(exc).__name__}: {str(exc)[:120]})") from None
    by_name: dict[str, list[Any]] = {}
    for group, ch in channels:
        by_name.setdefault(f"{group}/{ch.name}", []).append(ch)
        by_name.setdefault(ch.name, []).append(ch)
    header = list(by_name)
    if not header:
        raise LabFileError(f"{p}: a TDMS file with no channels (damaged or empty); expected logged channels")
    names = _pick(p, header, needed, optional, "channel")
    cols = {}
    for name in names:
        if len(by_name[name]) > 1:
            groups = [k.split("/", 1)[0] for k in header if "/" in k and k.split("/", 1)[1] == name]
            raise LabFileError(f"{p}: channel {name!r} is in the groups {', '.join(groups)}; expected "
                               f"'group/{name}' in the mapping")
        try:
            cols[name] = _as_float(p, name, by_name[name][0][:])
        except LabFileError:
            raise
        except Exception as exc:  # noqa: BLE001 - a damaged segment fails in the reader's own ways
            raise LabFileError(f"{p}: channel {name!r}: cannot read its data ({str(exc)[:120]})") from None
    steps, own, start_s = _waveform_timing(p, {n: by_name[n][0] for n in names})
    sizes = {n: c.size for n, c in cols.items() if n not in steps}  # a waveform channel has its own times
    if len(set(sizes.values())) > 1:
        raise LabFileError(f"{p}: channels of different lengths ({', '.join(f'{n}: {s}' for n, s in sizes.items())}); "
                           "expected one row per time (use one mapping per rate)")
    n = max((c.size for c in cols.values()), default=0)
    if n == 0 or any(c.size == 0 for c in cols.values()):
        raise LabFileError(f"{p}: the channels hold no samples")
    units = {name: u for name in names if isinstance(u := by_name[name][0].properties.get("unit_string"), str) and u}
    return Table(str(p), header, cols, np.arange(n), row_word="sample", own_times=own, start_s=start_s,
                 waveform_step_s=steps, units=units)


def _waveform_timing(p: Path, channels: dict[str, Any]) -> tuple[dict[str, float], dict[str, np.ndarray], float | None]:
    """The sample step, times [s] since the earliest start, and that start (epoch s) of waveform channels."""
    steps: dict[str, float] = {}
    starts: dict[str, int] = {}  # ns since the epoch
    for name, ch in channels.items():
        if "wf_increment" not in ch.properties:
            continue
        step = ch.properties["wf_increment"]
        if not isinstance(step, (int, float, np.number)) or not (math.isfinite(step) and step > 0):
            raise LabFileError(f"{p}: channel {name!r}: waveform increment {step!r}; expected a time step > 0 s")
        steps[name] = float(step)
        start = ch.properties.get("wf_start_time")
        if isinstance(start, np.datetime64):  # LabVIEW time stamps are UTC
            starts[name] = int(start.astype("datetime64[ns]").astype(np.int64))
    t0 = min(starts.values()) if len(starts) == len(steps) and starts else None
    own = {name: ch.time_track() + ((starts[name] - t0) * 1e-9 if t0 is not None else 0.0)  # offset + k step
           for name, ch in channels.items() if name in steps}
    return steps, own, (t0 * 1e-9 if t0 is not None else None)


def read_mdf(p: Path, needed: Sequence[str], optional: Sequence[str] = (),
             progress: Callable[[int], None] | None = None) -> Table:
    """An ASAM MDF 3/4 file: each channel with the time stamps of its channel group's master."""
    try:
        from asammdf import MDF
    except ImportError:
        raise LabFileError(f"{p}: reading MDF needs asammdf: pip install -e '.[lab]'") from None
    _quiet("asammdf")  # its own log lines would repeat our one line
    with open(p, "rb") as fh:
        mdf = _open_mdf(p, MDF, fh)
        try:
            cols, own, masters, header, start_s = _mdf_channels(p, mdf, needed, optional)
        finally:
            mdf.close()
    n = max((c.size for c in cols.values()), default=0)
    return Table(str(p), header, cols, np.arange(n), row_word="sample", own_times=own, start_s=start_s,
                 master_names=tuple(sorted(masters)))


def _quiet(package: str) -> None:
    names = [n for n in logging.root.manager.loggerDict if n == package or n.startswith(package + ".")]
    for name in {package, *names}:
        logging.getLogger(name).setLevel(logging.CRITICAL)


def _open_mdf(p: Path, mdf_class: Any, fh: Any) -> Any:
    hook = sys.unraisablehook
    # asammdf's __del__ fails on the half-built object of a damaged file; our one line says what is wrong
    sys.unraisablehook = lambda _: None
    try:
        try:
            return mdf_class(fh)
        except Exception as exc:  # noqa: BLE001 - asammdf raises MdfException, struct.error ... on a damaged file
            message = f"{p}: not a readable MDF file ({type(exc).__name__}: {str(exc)[:120]})"
        gc.collect()
    finally:
        sys.unraisablehook = hook
    raise LabFileError(message)


def _mdf_channels(p: Path, mdf: Any, needed: Sequence[str], optional: Sequence[str]) -> tuple[Any, ...]:
    masters = {mdf.groups[g].channels[i].name for g, i in mdf.masters_db.items()}
    header = sorted(set(mdf.channels_db))
    names = _pick(p, header, [n for n in needed if n not in masters], [n for n in optional if n not in masters],
                  "channel")
    cols, own = {}, {}
    for name in names:
        where = mdf.channels_db[name]
        if len(where) > 1:
            raise LabFileError(f"{p}: channel {name!r} is in the channel groups "
                               f"{', '.join(str(g) for g, _ in where)}; expected a unique name")
        try:
            sig = mdf.get(name, group=where[0][0], index=where[0][1], raw=False)
        except Exception as exc:  # noqa: BLE001 - a damaged block fails in the reader's own ways
            raise LabFileError(f"{p}: channel {name!r}: cannot read its data ({str(exc)[:120]})") from None
        cols[name] = _as_float(p, name, sig.samples)
        own[name] = np.asarray(sig.timestamps, dtype=float).ravel()
        if own[name].size != cols[name].size or cols[name].size == 0:
            raise LabFileError(f"{p}: channel {name!r} holds no samples or no time stamps")
    start = mdf.header.start_time
    start_s = (start if start.tzinfo else start.replace(tzinfo=timezone.utc)).timestamp()
    return cols, own, masters, header, start_s
