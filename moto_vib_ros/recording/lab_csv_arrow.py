"""A plain CSV parsed by pyarrow's CSV reader (C++, on every core): a lab file of an hour in a second.

Plain means one line per row, every row as wide as the header, each wanted cell a number (or a date-time
like the first row's) or empty. Anything else (blank lines, short rows, a bad cell) returns None, and
:func:`.lab_csv.read_csv`'s line reader reads the file, or names the line at fault. Both read the
layout (units row, decimal commas, date-time columns) with the same :class:`.lab_csv._Layout`.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from moto_vib_ros.recording.lab_csv import _Layout
from moto_vib_ros.recording.lab_formats import Table


def read(p: Path, sample: str, dialect: Any, header: list[str], idx: dict[str, int], layout: _Layout,
         above: int = 0) -> Table | None:
    """The table parsed by pyarrow's CSV reader (C++, both cores), when pyarrow is installed and the file
    (after ``above`` lines of preamble) is plain: one line per row, every row as wide as the header, each
    wanted cell a number (or a date-time like the first row's) or empty. None otherwise; the caller's
    reader then finds the line at fault."""
    try:
        import pyarrow as pa
        from pyarrow import csv as pacsv
    except ImportError:
        return None
    skip = above + 1  # the preamble and the header
    first = list(csv.reader(io.StringIO(sample), dialect))[1:3]  # the sample's first rows under the header
    if not first or len(first[0]) < len(header):
        return None
    if layout.first_row(p, skip + 1, {n: first[0][i].strip() for n, i in idx.items()}):
        skip += 1
        if len(first) < 2 or len(first[1]) < len(header):
            return None
        layout.first_row(p, skip + 1, {n: first[1][i].strip() for n, i in idx.items()})
    names = [f"c{i}" for i in range(len(header))]
    types = {f"c{i}": pa.timestamp("ns") if n in layout.date_times else pa.float64() for n, i in idx.items()}
    try:
        table = pacsv.read_csv(p, pacsv.ReadOptions(skip_rows=skip, column_names=names, encoding="utf-8"),
                               pacsv.ParseOptions(delimiter=dialect.delimiter, quote_char=dialect.quotechar or False,
                                                  ignore_empty_lines=True),
                               pacsv.ConvertOptions(column_types=types, include_columns=list(types),
                                                    null_values=[""], strings_can_be_null=False,
                                                    quoted_strings_can_be_null=True,
                                                    decimal_point="," if layout.decimal_comma else "."))
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError, OSError, ValueError):
        return None
    n = table.num_rows
    if n == 0 or _data_lines(p) != skip + n:  # blank lines or cells over two lines: line numbers need the other
        return None
    cols = {}
    for name, i in idx.items():
        col = table.column(f"c{i}")
        if name in layout.date_times:
            ns = col.cast(pa.int64()).fill_null(0).to_numpy()
            if np.any(ns % 1000):
                return None  # below a microsecond: as the line reader takes it (datetime)
            arr = (ns // 1000).astype(float) / 1e6  # whole microseconds (< 2^53), rounded once, as datetime does
            arr[col.is_null().to_numpy(zero_copy_only=False)] = math.nan
        else:
            arr = col.to_numpy(zero_copy_only=False).astype(float, copy=False)
        cols[name] = arr
    return Table(str(p), header, cols, np.arange(skip + 1, skip + 1 + n), units=layout.units,
                 date_time_columns=tuple(sorted(layout.date_times)), notes=tuple(layout.notes()))


def _data_lines(p: Path) -> int:
    """Lines of the file (a last line without a newline counted), read in 16 MiB blocks."""
    count, last = 0, b"\n"
    with open(p, "rb") as fh:
        while block := fh.read(1 << 24):
            count += block.count(b"\n")
            last = block[-1:]
    return count + (last != b"\n")
