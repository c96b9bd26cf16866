"""Tables of results written as CSV, one way for every tool: fixed columns, atomic replace."""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .atomic_files import write_atomic
from .runner.store import format_cell


def write_csv(path: Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str],
              float_format: str | None = None) -> Path:
    """Write `columns` of `rows` to `path` (floats by repr, or by `float_format` such as '.6g'); returns path.

    Raises:
        KeyError: a row lacks one of the columns.
    """
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow(format(row[k], float_format) if float_format and isinstance(row[k], float)
                        else format_cell(row[k]) for k in columns)
    write_atomic(path, buf.getvalue())
    return path
