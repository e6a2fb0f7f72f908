"""Tables a lab's scripts write: Parquet and Feather (pyarrow), HDF5 (pandas with PyTables).

A column is a column of the table (a named index too, as pandas writes a time index); numbers read as
floats (a missing value as NaN), date-times as seconds since the epoch (UTC where they carry no zone).
Rows are counted from 1 in error messages.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from moto_vib_ros.recording.lab_formats import LabFileError, Table, _pick

SUFFIXES = {".parquet": "Parquet", ".pq": "Parquet", ".feather": "Feather", ".arrow": "Feather",
            ".h5": "HDF5", ".hdf5": "HDF5", ".hdf": "HDF5"}
NEEDS = {"Parquet": "pyarrow: pip install -e '.[data]'", "Feather": "pyarrow: pip install -e '.[data]'",
         "HDF5": "PyTables: pip install -e '.[lab]'"}


def _frame(p: Path, kind: str) -> Any:
    """The file as a pandas DataFrame, its named or date-time index a column."""
    try:
        import pandas as pd

        if kind == "HDF5":
            import tables  # noqa: F401 - pandas' HDF5 reader; named in the refusal when absent
        else:
            import pyarrow  # noqa: F401
    except ImportError:
        raise LabFileError(f"{p}: reading {kind} needs {NEEDS[kind]}") from None
    try:
        if kind == "Parquet":
            df = pd.read_parquet(p)
        elif kind == "Feather":
            df = pd.read_feather(p)
        else:
            with pd.HDFStore(p, mode="r") as store:
                keys = store.keys()
                if len(keys) != 1:
                    raise LabFileError(f"{p}: {len(keys)} tables ({', '.join(keys) or 'none'}); expected an "
                                       "HDF5 file of one pandas table")
                df = store[keys[0]]
    except LabFileError:
        raise
    except Exception as exc:  # noqa: BLE001 - pyarrow, PyTables and pandas each raise their own on a damaged file
        first = str(exc).strip().splitlines()[0][:120] if str(exc).strip() else type(exc).__name__
        raise LabFileError(f"{p}: not a readable {kind} file ({first}); expected a table of columns") from None
    if not hasattr(df, "columns"):
        raise LabFileError(f"{p}: holds a {type(df).__name__}, not a table; expected a table of columns")
    if df.index.name is not None or isinstance(df.index, pd.DatetimeIndex):
        df = df.reset_index()
    df.columns = [str(c) for c in df.columns]
    return df


def _column(p: Path, name: str, series: Any) -> tuple[np.ndarray, bool]:
    """(values as floats, whether they were date-times)."""
    import pandas as pd

    if pd.api.types.is_datetime64_any_dtype(series):
        stamps = series.dt.tz_convert("UTC") if series.dt.tz is not None else series
        ns = stamps.astype("datetime64[ns]").to_numpy().astype("datetime64[ns]").view(np.int64)
        out = (ns // 1000).astype(float) / 1e6 + (ns % 1000) * 1e-9
        out[stamps.isna().to_numpy()] = np.nan
        return out, True
    if pd.api.types.is_bool_dtype(series) or not pd.api.types.is_numeric_dtype(series):
        what = "text" if pd.api.types.is_string_dtype(series) or series.dtype == object else str(series.dtype)
        raise LabFileError(f"{p}: column {name!r} holds {what} values; expected numbers or date-times")
    return series.to_numpy(dtype=float, na_value=np.nan), False


def read_columnar(p: Path, needed: Sequence[str], optional: Sequence[str] = (),
                  progress: Callable[[int], None] | None = None) -> Table:
    """The ``needed`` columns of a Parquet, Feather or HDF5 table and those of ``optional`` it has."""
    kind = SUFFIXES[p.suffix.lower()]
    df = _frame(p, kind)
    names = _pick(p, list(df.columns), needed, optional, "column")
    cols, dates = {}, []
    for name in names:
        cols[name], is_date = _column(p, name, df[name])
        if is_date:
            dates.append(name)
    if not len(df):
        raise LabFileError(f"{p}: a table of no rows; expected at least one row of values")
    return Table(str(p), list(df.columns), cols, np.arange(1, len(df) + 1), row_word="row",
                 date_time_columns=tuple(dates))
