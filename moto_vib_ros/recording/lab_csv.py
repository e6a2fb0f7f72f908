"""A lab's CSV, line by line: the layout read off its first rows (or as the mapping's ``csv:`` block says),
every cell checked, an error naming the file, line and column. A plain file goes to pyarrow's reader
(:mod:`.lab_csv_arrow`) first; this reader takes every other one.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from moto_vib_ros.recording.lab_formats import LabFileError, Table, _pick

PROGRESS_ROWS = 50000  # rows between progress updates while a CSV is parsed
DECIMAL_COMMA = re.compile(r"^[-+]?\d+,\d+$")  # "1,25": a locale that writes decimals with a comma
UNIT_CELL = re.compile(r"^[\[(]?\s*[A-Za-zµ°%][A-Za-z0-9µ°%/^*·²³ .\-]{0,15}\s*[\])]?$")  # "[ms]", "m/s^2", "(g)"
DATE_TIME = re.compile(r"^\d{4}-\d{2}-\d{2}[ T]\d{2}:\d{2}(:\d{2}(\.\d+)?)?(Z|[+-]\d{2}:?\d{2})?$")


@dataclass(frozen=True)
class CsvOptions:
    """How a CSV is written, as a mapping's ``csv:`` block says; what is None is read off the file.

    ``delimiter`` one character; ``decimal`` ``.`` or ``,``; ``units_row`` whether a units row stands under
    the header; ``skip_rows`` lines above the header (a logger's preamble); ``comment`` lines that start
    with it are not data.
    """

    delimiter: str | None = None
    decimal: str | None = None
    units_row: bool | None = None
    skip_rows: int = 0
    comment: str | None = None


def _dialect(sample: str, delimiter: str | None) -> Any:
    if delimiter is not None:
        return type("Given", (csv.excel,), {"delimiter": delimiter})
    try:
        return csv.Sniffer().sniff(sample, delimiters=",;\t ")
    except csv.Error:
        return csv.excel


class _Lines:
    """The file's lines after ``skip`` lines, without comment lines; ``before`` counts the lines left out
    so far, so that a row's file line is ``before + reader.line_num``."""

    def __init__(self, fh: Any, skip: int, comment: str | None) -> None:
        self.fh, self.comment, self.before = fh, comment, skip

    def __iter__(self) -> Any:
        for line in self.fh:
            if self.comment and line.lstrip().startswith(self.comment):
                self.before += 1
                continue
            yield line


# one pass over the file's lines (preamble, header, units row, rows): long, to name the line at fault
def read_csv(p: Path, needed: Sequence[str], optional: Sequence[str] = (),
             progress: Callable[[int], None] | None = None, options: CsvOptions | None = None) -> Table:
    """A CSV with a header row (delimiter detected: , ; tab or space; or as ``options`` say)."""
    opt = options or CsvOptions()
    try:
        fh = open(p, newline="", encoding="utf-8-sig")
    except OSError as exc:
        raise LabFileError(f"{p}: cannot read ({exc.strerror})") from None
    with fh:
        try:
            for _ in range(opt.skip_rows):
                fh.readline()
            top = fh.tell()
            sample = fh.read(65536)
        except UnicodeDecodeError:
            raise LabFileError(f"{p}: not a UTF-8 text file; expected a CSV with a header row") from None
        if opt.comment:
            sample = "".join(x for x in sample.splitlines(True) if not x.lstrip().startswith(opt.comment))
        fh.seek(top)
        lines_in = _Lines(fh, opt.skip_rows, opt.comment)
        reader = csv.reader(iter(lines_in), _dialect(sample, opt.delimiter))
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise LabFileError(f"{p}: empty file; expected a header row and data rows") from None
        except (UnicodeDecodeError, csv.Error):
            raise LabFileError(f"{p}: line {lines_in.before + 1}: not a readable header row; expected a CSV"
                               ) from None
        names = _pick(p, header, needed, optional, "column")
        idx = {n: header.index(n) for n in names}
        if not opt.comment:
            from moto_vib_ros.recording import lab_csv_arrow  # the reader of plain files, when pyarrow is there

            fast = lab_csv_arrow.read(p, sample, reader.dialect, header, idx,
                                      _Layout.of(reader.dialect.delimiter, opt), opt.skip_rows)
            if fast is not None:
                if progress is not None:
                    progress(p.stat().st_size)
                return fast
        cols: dict[str, list[float]] = {n: [] for n in names}
        lines: list[int] = []
        done = 0
        layout = _Layout.of(reader.dialect.delimiter, opt)
        try:
            for row in reader:
                line = lines_in.before + reader.line_num
                if not row or all(not c.strip() for c in row):
                    continue
                if len(row) < len(header):
                    raise LabFileError(f"{p}: line {line}: {len(row)} cells, expected {len(header)} "
                                       f"({', '.join(header)})")
                if not lines and layout.first_row(p, line, {n: row[i].strip() for n, i in idx.items()}):
                    continue  # a units row under the header
                for name, i in idx.items():
                    cols[name].append(layout.number(p, line, name, row[i].strip()))
                lines.append(line)
                if progress is not None and len(lines) % PROGRESS_ROWS == 0:
                    pos = fh.buffer.tell()  # the text layer's tell() is disabled while it is iterated
                    progress(pos - done)
                    done = pos
        except UnicodeDecodeError:
            raise LabFileError(f"{p}: line {lines_in.before + reader.line_num + 1}: not UTF-8 text") from None
        except csv.Error as exc:
            raise LabFileError(f"{p}: line {lines_in.before + reader.line_num}: {exc}") from None
    if progress is not None:
        progress(max(p.stat().st_size - done, 0))
    if not lines:
        raise LabFileError(f"{p}: a header row but no data rows; expected at least one row of values")
    return Table(str(p), header, {n: np.array(v, dtype=float) for n, v in cols.items()}, np.array(lines),
                 units=layout.units, date_time_columns=tuple(sorted(layout.date_times)), notes=tuple(layout.notes()))


@dataclass
class _Layout:
    """How a CSV writes its values, read off its first rows unless the mapping said (``given``): a units
    row under the header, decimal commas (a delimiter other than ',' and a first value such as 1,25),
    date-time columns (ISO 8601, UTC unless the cell says otherwise)."""

    delimiter: str
    decimal_comma: bool = False
    units: dict[str, str] = field(default_factory=dict)
    date_times: set[str] = field(default_factory=set)
    given: CsvOptions = field(default_factory=CsvOptions)
    _learnt: bool = False

    @classmethod
    def of(cls, delimiter: str, given: CsvOptions) -> _Layout:
        return cls(delimiter, decimal_comma=given.decimal == ",", given=given)

    def first_row(self, p: Path, line: int, cells: dict[str, str]) -> bool:
        """Learn the layout from the first row; True when it is a units row (to be skipped)."""
        if self._learnt:
            return False
        units = self.given.units_row
        if not self.units and units is not False and cells and (
                units or all(c and UNIT_CELL.match(c) and not _is_number(c) for c in cells.values())):
            self.units = {n: c.strip("[]() ") for n, c in cells.items()}
            return True
        self._learnt = True
        for name, c in cells.items():
            if DATE_TIME.match(c):
                self.date_times.add(name)
            elif self.given.decimal is None and self.delimiter != "," and DECIMAL_COMMA.match(c):
                self.decimal_comma = True
        return False

    def number(self, p: Path, line: int, name: str, cell: str) -> float:
        if not cell:
            return math.nan
        if name in self.date_times:
            try:  # naive date-times are UTC
                dt = datetime.fromisoformat(cell.replace("Z", "+00:00"))
            except ValueError:
                raise LabFileError(f"{p}: line {line}, column {name!r}: got {cell[:40]!r}, expected a date and "
                                   "time like the first row's (ISO 8601)") from None
            return (dt if dt.tzinfo else dt.replace(tzinfo=timezone.utc)).timestamp()
        text = cell.replace(",", ".", 1) if self.decimal_comma and "." not in cell else cell
        if "_" in text or (self.decimal_comma and "." in cell):  # '1_0' reads as 10 in Python; '1.234,5' is
            text = "?"  # a thousands separator no logger writes
        try:
            return float(text)
        except ValueError:
            comma = (" (a decimal comma? expected a decimal point)" if DECIMAL_COMMA.match(cell) and not
                     self.decimal_comma else "")
            raise LabFileError(f"{p}: line {line}, column {name!r}: got {cell[:40]!r}, expected a "
                               f"number{comma}") from None

    def notes(self) -> list[str]:
        """What was read off the file (what the mapping said is not repeated)."""
        out = []
        if self.given.delimiter is None and self.delimiter != ",":
            out.append(f"delimiter {self.delimiter!r}")
        if self.units and self.given.units_row is None:
            out.append("a units row under the header (" + ", ".join(f"{n}: {u}" for n, u in self.units.items()) + ")")
        if self.decimal_comma and self.given.decimal is None:
            out.append(f"decimal commas (delimiter {self.delimiter!r})")
        if self.date_times:
            out.append(f"date-time column {', '.join(sorted(self.date_times))} (UTC unless it says otherwise)")
        return out


def _is_number(cell: str) -> bool:
    try:
        float(cell.replace(",", "."))
        return True
    except ValueError:
        return False
