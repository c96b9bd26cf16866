"""Delimited text as data-acquisition systems write it: a time column and one column per channel.

Header and comment lines (``#``, ``%``, ``;`` or any line that is not all numbers) are allowed before the
data; after the first numeric row every row must be numeric and have the same number of fields.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .recording import MeasuredDataError, Recording

UNITS = {"strain": 1.0, "microstrain": 1e-6}
COMMENT = ("#", "%", ";", "//")


def _split(line: str, delimiter: str | None) -> list[str]:
    if delimiter:
        return [f.strip() for f in line.split(delimiter)]
    return [f for f in re.split(r"[,\t; ]+", line.strip()) if f]


def _numeric(fields: list[str]) -> list[float] | None:
    try:
        return [float(f) for f in fields]
    except ValueError:
        return None


def read_delimited(path: str | Path, *, unit: str = "microstrain", time_column: int | None = 0,
                   rate_hz: float | None = None, names: list[str] | None = None,
                   delimiter: str | None = None) -> Recording:
    """Parse a recording; time from `time_column` (seconds) or, with time_column None, from rate_hz."""
    path = Path(path)
    if unit not in UNITS:
        raise MeasuredDataError(path, f"unknown unit {unit!r}: use strain or microstrain")
    if time_column is None and not rate_hz:
        raise MeasuredDataError(path, "no time column: give the sample rate")
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise MeasuredDataError(path, f"cannot read: {exc}") from exc
    header: list[str] | None = None
    rows: list[list[float]] = []
    first_line = 0
    for no, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith(COMMENT):
            continue
        fields = _split(line, delimiter)
        values = _numeric(fields)
        if values is None:
            if rows:
                raise MeasuredDataError(path, f"non-numeric field in a data row: {line[:60]!r}", no)
            header = fields
            continue
        if rows and len(values) != len(rows[0]):
            raise MeasuredDataError(path, f"{len(values)} fields where the first data row (line {first_line}) "
                                          f"has {len(rows[0])}", no)
        if not rows:
            first_line = no
        rows.append(values)
        if time_column is not None and len(rows) > 1 and values[time_column] <= rows[-2][time_column]:
            raise MeasuredDataError(path, f"time {values[time_column]:g} s does not increase "
                                          f"(previous {rows[-2][time_column]:g} s)", no)
    if not rows:
        raise MeasuredDataError(path, "no numeric rows")
    data = np.array(rows)
    if time_column is not None:
        if not 0 <= time_column < data.shape[1]:
            raise MeasuredDataError(path, f"time column {time_column} out of range 0..{data.shape[1] - 1}")
        t = data[:, time_column]
        channels = np.delete(data, time_column, axis=1)
        col_names = [h for i, h in enumerate(header or []) if i != time_column]
    else:
        t = np.arange(len(data)) / rate_hz
        channels, col_names = data, list(header or [])
    if channels.shape[1] == 0:
        raise MeasuredDataError(path, "no channel columns besides time")
    if names:
        if len(names) != channels.shape[1]:
            raise MeasuredDataError(path, f"{len(names)} channel names for {channels.shape[1]} channels")
        col_names = list(names)
    if len(col_names) != channels.shape[1]:
        col_names = [f"ch{i + 1}" for i in range(channels.shape[1])]
    return Recording(t=t - t[0], strain=channels * UNITS[unit], names=col_names, source=str(path))
