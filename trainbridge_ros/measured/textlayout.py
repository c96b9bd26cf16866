"""How a data-acquisition text export is laid out, found from its first lines: delimiter, decimal mark,
header and unit rows, the time column and what its values are (seconds, epoch ns, ISO 8601 or European
date-time). One pass over a few hundred lines; the data rows are read in blocks by `delimited`.
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from datetime import datetime, timezone
from enum import Enum

from .recording import MeasuredDataError
from .units import unit_from_label

COMMENT = ("#", "%", "//")
SNIFF_LINES = 400
DECIMAL_COMMA = re.compile(r"^[-+]?\d+,\d+([eE][-+]?\d+)?$")
EUROPEAN = re.compile(r"^(\d{1,2})\.(\d{1,2})\.(\d{4})[ T](\d{1,2}):(\d{2}):(\d{2})(?:[.,](\d+))?$")
DATE_ONLY = re.compile(r"^(\d{4}-\d{2}-\d{2}|\d{1,2}\.\d{1,2}\.\d{4})$")
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
TIME_UNIT_LABELS = {"s": "s", "sec": "s", "ms": "ms", "msec": "ms", "us": "us", "µs": "us", "μs": "us", "ns": "ns"}
UNIT_SHAPED = re.compile(r"^(\[.*\]|\(.*\)|[^\s/]{0,4}/[^\s/]{1,4}|[µμ]\S{0,6}|\S*[εΕ]\S*)$")
HEADER_TIME_UNIT = re.compile(r"(?:\[\s*(\S+?)\s*\]|\(\s*(\S+?)\s*\)|[_ ](\w+))$")
EPOCH_NS_MIN = 1e17  # as seconds this would be 3e9 years; as ns it is 1973 onwards
MAX_SPAN_S = 2.0**31  # a ROS stamp's sec is an int32


class TimeKind(str, Enum):
    """What the time column holds."""

    SECONDS = "seconds"      # numbers, scaled by the time unit
    EPOCH_NS = "epoch_ns"    # integer nanoseconds since 1970
    DATETIME = "datetime"    # ISO 8601 or dd.mm.yyyy hh:mm:ss[,fff]
    NONE = "none"            # no time column: from the sample rate


@dataclass(frozen=True)
class TextLayout:
    """Everything needed to read the data rows; `first_data_line` is 1-based."""

    delimiter: str | None   # None: runs of whitespace
    decimal: str            # "." or ","
    n_fields: int           # fields of a data row (a split date-time counts as one)
    header: list[str] | None
    unit_row: list[str] | None
    first_data_line: int
    time_column: int | None
    time_kind: TimeKind
    time_scale_s: float     # seconds per time-column unit (SECONDS) or 1e-9 (EPOCH_NS)
    split_datetime: bool    # whitespace-delimited 'date time' fills two fields
    trailing_delimiter: bool = False  # every line ends with the delimiter (spreadsheet exports): not a field

    @property
    def field_names(self) -> list[str] | None:
        """The header when it names every field of a data row, else None."""
        return self.header if self.header and len(self.header) == self.n_fields else None

    def fields(self, line: str) -> list[str]:
        """The fields of a data line, an empty field after a trailing delimiter dropped."""
        fields = split(line, self.delimiter)
        return fields[:-1] if self.trailing_delimiter and fields and not fields[-1] else fields

    def describe(self) -> dict:
        """JSON-ready record of what was found (for the bag metadata)."""
        return {"delimiter": self.delimiter or "whitespace", "decimal": self.decimal,
                "header": self.header, "unit_row": self.unit_row, "first_data_line": self.first_data_line,
                "time_column": self.time_column, "time_kind": self.time_kind.value,
                "time_scale_s": self.time_scale_s, "trailing_delimiter": self.trailing_delimiter}


def split(line: str, delimiter: str | None) -> list[str]:
    """Fields of one line (stripped; quotes around a field dropped). A quoted field may hold the delimiter, as
    spreadsheets write decimal commas in comma-separated files: "0,002","1534,2"."""
    if delimiter and '"' in line:
        fields = next(csv.reader([line], delimiter=delimiter, skipinitialspace=True))
    else:
        fields = line.split(delimiter) if delimiter else line.split()
    return [f.strip().strip('"') for f in fields]


def parse_datetime(text: str) -> int:
    """ns since 1970 (UTC) of an ISO 8601 or European 'dd.mm.yyyy hh:mm:ss[,fff]' date-time; naive = UTC."""
    m = EUROPEAN.match(text)
    if m:
        d, mo, y, h, mi, s, frac = m.groups()
        dt = datetime(int(y), int(mo), int(d), int(h), int(mi), int(s), tzinfo=timezone.utc)
        frac_ns = int((frac or "0").ljust(9, "0")[:9])
    else:
        iso = text.replace(",", ".").replace("Z", "+00:00")
        frac_ns = 0
        fm = re.search(r"\.(\d+)", iso)
        if fm:  # fromisoformat keeps microseconds only: keep ns ourselves
            frac_ns = int(fm.group(1).ljust(9, "0")[:9])
            iso = iso[:fm.start()] + iso[fm.end():]
        dt = datetime.fromisoformat(iso)
        if dt.tzinfo is None:
            dt = dt.replace(tzinfo=timezone.utc)
    return int(dt.timestamp()) * 1_000_000_000 + frac_ns


def is_datetime(text: str) -> bool:
    try:
        parse_datetime(text)
    except ValueError:
        return False
    return True


DIGIT_GROUPING = ("digits grouped by a thousands separator (a '.' with decimal commas, a space, or both marks in one "
                  "cell: '1.534' must not read as 1.534), which is not read: export the numbers without digit grouping")
# '1 534,2': a space (French and Nordic locales also a no-break or narrow no-break space) between groups of three
SPACE_GROUPED = re.compile(r"[+-]?\d{1,3}([ \u00a0\u202f]\d{3})+([.,]\d*)?([eE][+-]?\d+)?")


def number(text: str, decimal: str) -> float:
    """A float of a data cell; empty and NaN cells are NaN (dropouts). Raises ValueError otherwise, also for a
    '.' in a decimal-comma cell: there it can only group digits, and '1.534' must not read as 1.534."""
    if not text or text.lower() in ("nan", "-nan", "n/a", "na"):
        return float("nan")
    if decimal == ",":
        if "." in text:
            raise ValueError(DIGIT_GROUPING)
        text = text.replace(",", ".")
    return float(text)


def grouping_hint(fields: list[str], decimal: str) -> str:
    """'; <why>' when a cell that is no number groups its digits (a '.' with decimal commas, or both marks)."""
    grouped = any(("." in f and "," in f) or (decimal == "," and "." in f and f.lstrip("+-").replace(".", "").isdigit())
                  or SPACE_GROUPED.fullmatch(f) for f in fields)
    return f"; {DIGIT_GROUPING}" if grouped else ""


def _delimiter(lines: list[str], given: str | None) -> str | None:
    if given:
        return None if given in (" ", "whitespace") else given.replace("\\t", "\t")
    sample = lines[-min(len(lines), 20):]
    for cand in ("\t", ";"):
        if all(cand in ln for ln in sample):
            return cand
    if all("," in ln for ln in sample) and not any(" " in ln.strip() for ln in sample):
        return ","
    if all("," in ln for ln in sample) and all(len(ln.split(",")) == len(sample[0].split(",")) for ln in sample):
        # commas and spaces: comma-delimited unless every comma sits inside a whitespace field as a decimal
        if not all(all(DECIMAL_COMMA.match(f) or "," not in f or ":" in f for f in ln.split()) for ln in sample):
            return ","
    return None


def _decimal(rows: list[list[str]], delimiter: str | None, given: str | None) -> str:
    if given:
        if given not in (".", ","):
            raise ValueError(f"decimal mark {given!r}: allowed '.' or ','")
        return given
    # a comma inside a comma-separated field can only be there quoted: then it is the decimal mark
    return "," if any(DECIMAL_COMMA.match(f) for r in rows for f in r) else "."


def _is_data(fields: list[str], decimal: str, time_column: int | None, n_expected: int | None) -> bool:
    if n_expected is not None and len(fields) != n_expected:
        return False
    numeric = 0
    for k, f in enumerate(fields):
        if k == time_column and is_datetime(f):
            numeric += 1
            continue
        try:
            v = number(f, decimal)
        except ValueError:
            return False
        numeric += v == v
    return numeric > 0


def _merge_split_datetime(fields: list[str], tc: int) -> list[str]:
    return fields[:tc] + [f"{fields[tc]} {fields[tc + 1]}"] + fields[tc + 2:]


def sniff(path: object, lines: list[tuple[int, str]], *, delimiter: str | None = None,
          decimal: str | None = None, time_column: int | str | None = 0, time_unit: str | None = None
          ) -> TextLayout:
    """The layout of a text export from its first (line number, text) pairs (comments and blanks removed).

    Raises:
        MeasuredDataError: naming the file, line and reason when no data row can be found.
    """
    if not lines:
        raise MeasuredDataError(path, "no data rows (the file is empty or all comments)")
    texts = [t for _, t in lines]
    delim = _delimiter(texts, delimiter)
    rows = [split(t, delim) for t in texts]
    # "t;a;b;" on every line: the last, empty field is the delimiter's, not a nameless channel of dropouts
    trailing = delim is not None and all(len(r) > 1 and not r[-1] for r in rows)
    if trailing:
        rows = [r[:-1] for r in rows]
    try:
        dec = _decimal(rows, delim, decimal)
    except ValueError as exc:
        raise MeasuredDataError(path, str(exc)) from exc
    if dec == "," and delim == "," and not any('"' in t for t in texts):
        raise MeasuredDataError(path, "decimal comma with comma-delimited fields: give --delimiter ';' or tab")
    header = None
    if isinstance(time_column, str):
        header_rows = [r for r in rows if time_column in r]
        if not header_rows:
            raise MeasuredDataError(path, f"no column named {time_column!r} in the header")
        tc: int | None = header_rows[0].index(time_column)
    else:
        tc = time_column
    split_dt = False
    start = None
    for k, fields in enumerate(rows):
        if tc is not None and delim is None and len(fields) > tc + 1 and DATE_ONLY.match(fields[tc]):
            merged = _merge_split_datetime(fields, tc)
            if _is_data(merged, dec, tc, None):
                split_dt, start = True, k
                break
        if _is_data(fields, dec, tc, None):
            start = k
            break
    if start is None:
        hint = grouping_hint([f for r in rows for f in r], dec)
        raise MeasuredDataError(path, f"no data row in the first {len(lines)} non-comment lines (line "
                                      f"{lines[0][0]}: {texts[0][:60]!r}); check --delimiter / --decimal{hint}")
    first = _merge_split_datetime(rows[start], tc) if split_dt else rows[start]
    n_fields = len(first)
    before = [r for r in rows[:start] if len(r) == n_fields]
    unit_row = None
    if before and (_unit_like(before[-1], tc) or (len(before) > 1 and _unit_shaped(before[-1], tc))):
        unit_row, before = before[-1], before[:-1]
    if before:
        header = before[-1]
    time_unit = _file_time_unit(path, header, unit_row, tc, time_unit)
    kind, scale = _time_kind(path, first, tc, lines[start][0], time_unit, dec)
    return TextLayout(delim, dec, n_fields, header, unit_row, lines[start][0], tc, kind, scale, split_dt,
                      trailing)


def _unit_like(fields: list[str], tc: int | None) -> bool:
    cells = [f for k, f in enumerate(fields) if k != tc and f]
    return bool(cells) and all(unit_from_label(f) for f in cells)


def _file_time_unit(path: object, header: list[str] | None, unit_row: list[str] | None, tc: int | None,
                    given: str | None) -> str | None:
    """The time unit: the one the file names for its time column (unit row, else 'Time [ms]', 'time_ms' in
    the header), which a different --time-unit contradicts; else the given one. A file in ms read as
    seconds would give a sample rate 1000 times too low and every speed and frequency with it."""
    named = None
    if tc is not None and unit_row and tc < len(unit_row):
        named = TIME_UNIT_LABELS.get(unit_row[tc].strip("[]() ").lower())
    if named is None and tc is not None and header and tc < len(header):
        m = HEADER_TIME_UNIT.search(header[tc])
        label = next((g for g in m.groups() if g), "") if m else ""
        named = TIME_UNIT_LABELS.get(label.lower())
    if named and given and given != named:
        raise MeasuredDataError(path, f"--time-unit {given} contradicts the file, whose time column is in "
                                      f"{named!r}; leave --time-unit out or correct it")
    return named or given


def _unit_shaped(fields: list[str], tc: int | None) -> bool:
    """A row under a header whose every channel cell reads like a unit, known or not ('µV/V', 'mm/m', '[kN]'):
    a unit row, never the header (its unknown units are then refused per channel, not taken as names)."""
    cells = [f for k, f in enumerate(fields) if k != tc and f]
    return bool(cells) and all(UNIT_SHAPED.match(f) for f in cells)


def _time_kind(path: object, first: list[str], tc: int | None, line: int, time_unit: str | None,
               decimal: str) -> tuple[TimeKind, float]:
    if tc is None:
        return TimeKind.NONE, 0.0
    if not 0 <= tc < len(first):
        raise MeasuredDataError(path, f"time column {tc} out of range 0..{len(first) - 1}", line)
    if time_unit is not None and time_unit not in TIME_UNITS:
        raise MeasuredDataError(path, f"time unit {time_unit!r}: allowed {', '.join(TIME_UNITS)}")
    cell = first[tc]
    try:
        value = number(cell, decimal)
    except ValueError:
        if is_datetime(cell):
            return TimeKind.DATETIME, 1e-9
        raise MeasuredDataError(path, f"time cell {cell!r} is neither a number nor an ISO 8601 / "
                                      f"dd.mm.yyyy hh:mm:ss date-time", line) from None
    if time_unit == "ns" or (time_unit is None and value >= EPOCH_NS_MIN and cell.lstrip("-").isdigit()):
        return TimeKind.EPOCH_NS, 1e-9
    return TimeKind.SECONDS, TIME_UNITS[time_unit or "s"]
