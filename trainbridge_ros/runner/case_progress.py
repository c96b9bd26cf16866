"""How far each running case has got, so the progress line moves during long cases (a 50-car pass takes
minutes, and a sweep of one such speed printed nothing until it finished).

A worker that takes a `progress` argument gets a reporter. In a process pool it writes the case's fraction
done to a small file of its own in a folder the runner owns (write, then rename: a reader sees a whole
number or none); files need no lock, so a worker killed mid-write blocks nobody. In this process (the inline
pool) it calls the progress line directly. Dask workers may run on other machines: they report per case only.
"""

from __future__ import annotations

import inspect
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from ..atomic_files import write_atomic

REPORT_EVERY_S = 1.0  # a reporter writes at most this often (a short case writes nothing)


def takes_progress(worker: Callable[..., Any]) -> bool:
    """Whether the worker accepts a `progress` keyword (a callable taking the fraction done, 0..1)."""
    try:
        return "progress" in inspect.signature(worker).parameters
    except (TypeError, ValueError):  # a builtin or a C callable: no signature to read
        return False


class FileReporter:
    """Picklable: sent with the case to a worker process; records the fraction done in its file."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._last = float("-inf")

    def __call__(self, fraction: float) -> None:
        now = time.monotonic()
        if now - self._last < REPORT_EVERY_S:
            return
        self._last = now
        write_atomic(self.path, repr(float(fraction)), durable=False)  # a lost update is replaced within a second


def report_to(worker: Callable[..., Mapping[str, Any]], reporter: Callable[[float], None],
              case: Any) -> Mapping[str, Any]:
    """The worker's result, with its progress going to the reporter (module level: picklable in a partial)."""
    return worker(case, progress=reporter)


class ProgressFolder:
    """The files of the cases in flight; `fraction(ids)` sums what they report (missing or torn: 0)."""

    def __init__(self) -> None:
        self._tmp = tempfile.TemporaryDirectory(prefix="trainbridge-progress-")
        self.root = Path(self._tmp.name)

    def reporter(self, case_id: str) -> FileReporter:
        return FileReporter(self.root / f"{case_id}.progress")

    def fraction(self, case_ids: Iterable[str]) -> float:
        total = 0.0
        for cid in case_ids:
            try:
                total += min(max(float((self.root / f"{cid}.progress").read_text()), 0.0), 1.0)
            except (OSError, ValueError):  # not written yet
                pass
        return total

    def forget(self, case_id: str) -> None:
        (self.root / f"{case_id}.progress").unlink(missing_ok=True)

    def close(self) -> None:
        self._tmp.cleanup()
