"""Delimited text as data-acquisition systems write it, read in blocks of rows (bounded memory).

The layout (delimiter, decimal mark, header and unit rows, time column) comes from `textlayout.sniff`;
comment lines (``#``, ``%``, ``//``) and blank lines are skipped anywhere. Empty and NaN cells are
dropouts: kept as NaN, never filled here. The time column must be finite and strictly increasing.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from itertools import islice
from pathlib import Path

import numpy as np

from .recording import MeasuredDataError, Recording
from .textlayout import (
    COMMENT,
    MAX_SPAN_S,
    SNIFF_LINES,
    TextLayout,
    TimeKind,
    grouping_hint,
    number,
    parse_datetime,
    sniff,
)
from .units import ChannelUnit, unit_from_label, unit_label_in_name

BLOCK_ROWS = 20000


@dataclass(frozen=True)
class Block:
    """Rows of one block: t_s [s] since the first sample (n,), raw channel values (n, channels)."""

    t_s: np.ndarray
    values: np.ndarray
    first_line: int


class DelimitedReader:
    """A text export opened for reading: layout, channel names and units found; rows read by `blocks()`.

    Args:
        columns: channels to keep, by header name or 0-based file column (default: all but time).
        names: names for the kept channels (default: the header, else ch1, ch2, ...).
        time_column: 0-based index or header name of the time column; None: none, use rate_hz.
        time_unit: s, ms, us or ns; default seconds (integer values >= 1e17 are taken as epoch ns).
    """

    def __init__(self, path: str | Path, *, encoding: str = "utf-8-sig", delimiter: str | None = None,
                 decimal: str | None = None, time_column: int | str | None = 0, time_unit: str | None = None,
                 rate_hz: float | None = None, columns: list[str] | None = None, names: list[str] | None = None,
                 block_rows: int = BLOCK_ROWS) -> None:
        self.path = Path(path)
        self.encoding = encoding
        self.block_rows = block_rows
        if time_column is None and not (rate_hz and rate_hz > 0):
            raise MeasuredDataError(self.path, "no time column: give the sample rate (--rate, > 0)")
        self.rate_hz = rate_hz
        try:
            "".encode(encoding)
        except LookupError as exc:
            raise MeasuredDataError(self.path, f"unknown encoding {encoding!r} (e.g. utf-8, cp1252, latin-1)") from exc
        head = list(islice(self._lines(), SNIFF_LINES))
        self.layout: TextLayout = sniff(self.path, head, delimiter=delimiter, decimal=decimal,
                                        time_column=time_column, time_unit=time_unit)
        self.columns, self.names = self._select(columns, names)
        self.units_in_file = [self._unit_in_file(c) for c in self.columns]
        self.start_ns: int | None = None  # epoch ns of the first sample, when the time column says it
        self._t0: float | int | None = None
        self._in_ns = self.layout.time_kind in (TimeKind.EPOCH_NS, TimeKind.DATETIME)

    def _unit_in_file(self, column: int) -> str | None:
        """The unit label the file gives a column: its unit-row cell, else a unit in brackets after its header
        name ('DMS 1 [mV/V]': read as microstrain, 0.81 mV/V was 0.81 µε, exit 0); both must agree."""
        lay = self.layout
        row = lay.unit_row[column] if lay.unit_row else None
        name = lay.field_names[column] if lay.field_names else None
        named = unit_label_in_name(name) if name else None
        if row and named and unit_from_label(row) != unit_from_label(named):
            raise MeasuredDataError(self.path, f"column {name!r}: its name says {named!r} but the unit row says "
                                               f"{row!r}; give --unit with the channel's real unit")
        return row or named

    def _lines(self) -> Iterator[tuple[int, str]]:
        """(1-based line number, stripped text) of every line that is neither blank nor a comment."""
        try:
            with open(self.path, encoding=self.encoding, newline=None) as f:
                no = 0
                for no, raw in enumerate(f, start=1):  # noqa: B007 - no is reported on a decode error
                    line = raw.strip()
                    if line and not line.startswith(COMMENT):
                        yield no, line
        except UnicodeDecodeError as exc:
            raise MeasuredDataError(self.path, f"not {self.encoding.removesuffix('-sig')} text after line {no} "
                                               f"({exc.reason}); give --encoding (Windows exports: cp1252)") from exc
        except OSError as exc:
            raise MeasuredDataError(self.path, f"cannot read: {exc.strerror or exc}") from exc

    def _select(self, columns: list[str] | None, names: list[str] | None) -> tuple[list[int], list[str]]:
        lay = self.layout
        channel_cols = [k for k in range(lay.n_fields) if k != lay.time_column]
        header = lay.field_names
        if columns:
            picked = []
            for c in columns:
                if header and c in header:
                    k = header.index(c)
                elif c.isdigit() and int(c) < lay.n_fields:
                    k = int(c)
                else:
                    have = ", ".join(header) if header else f"0..{lay.n_fields - 1}"
                    raise MeasuredDataError(self.path, f"no column {c!r}; columns are {have}")
                if k == lay.time_column:
                    raise MeasuredDataError(self.path, f"column {c!r} is the time column")
                picked.append(k)
            channel_cols = picked
        if not channel_cols:
            raise MeasuredDataError(self.path, "no channel columns besides time")
        if names:
            if len(names) != len(channel_cols):
                raise MeasuredDataError(self.path, f"{len(names)} channel names for {len(channel_cols)} channels")
            return channel_cols, list(names)
        if header:
            blank = [k for k in channel_cols if not header[k]]
            if blank:  # a channel named '' in the bag, which compare cannot match to a gauge
                raise MeasuredDataError(self.path, f"column {blank[0]} has no name in the header; leave it out "
                                                   "(--columns) or name every channel (--channels)")
            return channel_cols, [header[k] for k in channel_cols]
        return channel_cols, [f"ch{i + 1}" for i in range(len(channel_cols))]

    def _raw_blocks(self) -> Iterator[tuple[int, list[str]]]:
        """(line number of the first, raw lines) of the data part, block_rows lines at a time."""
        no = self.layout.first_data_line
        try:
            with open(self.path, encoding=self.encoding, newline=None) as f:
                for _ in islice(f, no - 1):  # the header part, already read by sniff
                    pass
                while raw := list(islice(f, self.block_rows)):
                    yield no, raw
                    no += len(raw)
        except UnicodeDecodeError as exc:
            raise MeasuredDataError(self.path, f"not {self.encoding.removesuffix('-sig')} text after line {no} "
                                               f"({exc.reason}); give --encoding (Windows exports: cp1252)") from exc
        except OSError as exc:
            raise MeasuredDataError(self.path, f"cannot read: {exc.strerror or exc}") from exc

    def blocks(self) -> Iterator[Block]:
        """The data rows in blocks of at most block_rows; raises MeasuredDataError naming the line."""
        lay = self.layout
        fast = lay.time_kind in (TimeKind.SECONDS, TimeKind.NONE) and not lay.split_datetime
        previous = None  # absolute time of the last row of the previous block
        count = 0
        for first, raw in self._raw_blocks():
            chunk = None
            parsed = self._fast(raw, count) if fast else None
            if parsed is None:
                chunk = _kept(first, raw)
                if not chunk:
                    continue
                parsed = self._slow(chunk, count)
            t_abs, values = parsed
            if self._t0 is None:
                self._t0 = t_abs[0]
                self.start_ns = int(t_abs[0]) if self._in_ns else None
            problem = self._time_problem(t_abs, previous)
            if problem:
                row, reason = problem
                raise MeasuredDataError(self.path, reason, (chunk or _kept(first, raw))[row][0])
            previous = t_abs[-1]
            count += len(t_abs)
            yield Block(self._relative(t_abs), values, first)

    def _relative(self, t_abs: np.ndarray) -> np.ndarray:
        if self._in_ns:
            return (t_abs - self._t0).astype(np.float64) * 1e-9
        return t_abs - self._t0

    def _fast(self, raw: list[str], count: int) -> tuple[np.ndarray, np.ndarray] | None:
        """All rows at once through numpy's text parser; None when a row needs a closer look (a comment,
        an empty or NaN cell, a non-finite time, a row with another number of fields, a grouped digit)."""
        lay = self.layout
        text = "".join(raw)
        if '"' in text:  # quoted fields may hold the delimiter: split row by row
            return None
        counts = field_counts(text, lay.delimiter)
        if counts is None:
            return None
        # one number per field on every line: an empty cell on one line and a space-grouped '1 534,2' on
        # another would otherwise fill the table's size and shift the values between them
        fields, numbers = counts
        if (fields != lay.n_fields + lay.trailing_delimiter).any() or (numbers != lay.n_fields).any():
            return None
        if lay.delimiter:
            text = text.replace(lay.delimiter, " ")
        if lay.decimal == ",":
            if "." in text:  # digit grouping: the row-by-row path refuses it, naming the line
                return None
            text = text.replace(",", ".")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                flat = np.fromstring(text, sep=" ")
        except (ValueError, DeprecationWarning):
            return None
        if flat.size != len(fields) * lay.n_fields or not len(fields):
            return None
        table = flat.reshape(len(fields), lay.n_fields)
        if lay.time_kind == TimeKind.NONE:
            t = (count + np.arange(len(table))) / self.rate_hz
        else:
            t = table[:, lay.time_column] * lay.time_scale_s
            if not np.isfinite(t).all():
                return None
        values = table[:, self.columns]
        values[~np.isfinite(values)] = np.nan
        return t, values

    def _slow(self, chunk: list[tuple[int, str]], count: int) -> tuple[np.ndarray, np.ndarray]:
        lay = self.layout
        t = np.empty(len(chunk), dtype=np.int64 if self._in_ns else np.float64)
        values = np.empty((len(chunk), len(self.columns)))
        for i, (no, line) in enumerate(chunk):
            fields = lay.fields(line)
            if lay.split_datetime and len(fields) == lay.n_fields + 1:
                tc = lay.time_column
                fields = fields[:tc] + [f"{fields[tc]} {fields[tc + 1]}"] + fields[tc + 2:]
            if len(fields) != lay.n_fields:
                raise MeasuredDataError(self.path, f"{len(fields)} fields where the first data row (line "
                                                   f"{lay.first_data_line}) has {lay.n_fields}", no)
            t[i] = self._time(fields, count + i, no)
            for j, c in enumerate(self.columns):
                try:
                    values[i, j] = number(fields[c], lay.decimal)
                except ValueError:
                    raise MeasuredDataError(self.path, f"non-numeric field {fields[c][:30]!r} in column {c} of a "
                                                       f"data row{grouping_hint([fields[c]], lay.decimal)}",
                                            no) from None
        values[~np.isfinite(values)] = np.nan
        return t, values

    def _time(self, fields: list[str], index: int, no: int) -> float | int:
        lay = self.layout
        if lay.time_kind == TimeKind.NONE:
            return index / self.rate_hz
        cell = fields[lay.time_column]
        try:
            if lay.time_kind == TimeKind.DATETIME:
                return parse_datetime(cell)
            if lay.time_kind == TimeKind.EPOCH_NS:
                return int(cell)
            value = number(cell, lay.decimal) * lay.time_scale_s
        except ValueError:
            raise MeasuredDataError(self.path, f"time cell {cell[:40]!r} is not a {lay.time_kind.value} value"
                                               f"{grouping_hint([cell], lay.decimal)}", no) from None
        if not np.isfinite(value):
            raise MeasuredDataError(self.path, f"time cell {cell!r} is not a finite number", no)
        return value

    def _time_problem(self, t_abs: np.ndarray, previous: float | int | None) -> tuple[int, str] | None:
        """(row, reason) of the first row whose time does not increase or spans beyond a ROS stamp, or None."""
        joined = t_abs if previous is None else np.concatenate(([previous], t_abs))
        bad = np.flatnonzero(np.diff(joined) <= 0)
        scale = 1e-9 if self._in_ns else 1.0
        if len(bad):
            before = float(joined[bad[0]] - self._t0) * scale
            return int(bad[0]) + (0 if previous is None else -1) + 1, (
                f"time does not increase (previous row at {before:.6g} s from the start)")
        span = float(t_abs[-1] - self._t0) * scale
        if span >= MAX_SPAN_S:
            return len(t_abs) - 1, (f"time column spans {span:.3g} s, beyond a ROS stamp (2^31 s): is it in ns "
                                    f"or ms? give --time-unit")
        return None


def _kept(first: int, raw: list[str]) -> list[tuple[int, str]]:
    """(line number, stripped text) of the raw lines that are neither blank nor comments."""
    stripped = [(first + i, line.strip()) for i, line in enumerate(raw)]
    return [(no, line) for no, line in stripped if line and not line.startswith(COMMENT)]


def field_counts(text: str, delimiter: str | None) -> tuple[np.ndarray, np.ndarray] | None:
    """Fields, and runs of characters that are neither blank nor the delimiter (the numbers numpy's parser
    reads), on each non-blank line of text (vectorized over bytes); None for a multi-character delimiter."""
    if delimiter is not None and len(delimiter) != 1:
        return None
    b = np.frombuffer(text.encode(), dtype=np.uint8)
    newline = b == 10
    line = np.concatenate(([0], np.cumsum(newline)[:-1])) if len(b) else np.zeros(0, dtype=np.int64)
    n_lines = int(line[-1]) + 1 if len(b) else 0
    space = (b == 32) | (b == 9) | (b == 13) | newline
    content = np.bincount(line[~space], minlength=n_lines) > 0
    gap = space if delimiter is None else space | (b == ord(delimiter))
    starts = ~gap & np.concatenate(([True], gap[:-1]))
    runs = np.bincount(line[starts], minlength=n_lines)
    if delimiter is None:
        return runs[content], runs[content]
    fields = np.bincount(line[b == ord(delimiter)], minlength=n_lines) + 1
    return fields[content], runs[content]


def read_delimited(path: str | Path, *, unit: str = "microstrain", **options: object) -> Recording:
    """A whole (small) recording in memory; strain = values scaled by a strain unit (strain, microstrain).

    Options are those of DelimitedReader; large files go through DelimitedReader.blocks() instead.
    """
    reader = DelimitedReader(path, **options)
    blocks = list(reader.blocks())
    if not blocks:
        raise MeasuredDataError(path, "no data rows")
    t = np.concatenate([b.t_s for b in blocks])
    values = np.concatenate([b.values for b in blocks])
    try:
        strain = ChannelUnit(unit).to_strain(values)
    except ValueError as exc:
        raise MeasuredDataError(path, str(exc)) from exc
    return Recording(t=t, strain=strain, names=reader.names, source=str(path))
