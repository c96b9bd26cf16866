"""Run cases on a pool into a store: resume, fault isolation, progress, and a clean stop on Ctrl-C / SIGTERM."""

from __future__ import annotations

import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, Future, wait
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import partial
from typing import Any

from .case import Case
from .case_progress import ProgressFolder, report_to, takes_progress
from .errors import WorkerDiedError
from .pools import Pool
from .store import COMPLETE, INCOMPLETE, RUNNING, STATUS_FAILED, STATUS_OK, CaseStore, check_finite

Worker = Callable[[Case], Mapping[str, Any]]
Progress = Callable[[float, int], None]  # (cases finished [+ running fractions if it takes_fractions], to run)
POLL_S = 1.0  # how often the progress line looks at the running cases' reports


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so the runner stops the same way as on Ctrl-C."""


@dataclass
class Outcome:
    """What a run left in its store, for the cases asked for (in their order)."""

    rows: list[dict[str, Any]]  # one per case with a result
    failed: list[dict[str, Any]] = field(default_factory=list)  # one per case that failed, with its error
    resumed: int = 0  # cases found done in the store and not run again

    @property
    def complete(self) -> bool:
        return not self.failed

    def in_order_of(self, cases: Sequence[Case]) -> Outcome:
        """Rows and failures in the order of `cases` (the cases were run in another, runner/order.py)."""
        rank = {c.id: k for k, c in enumerate(cases)}
        return Outcome(sorted(self.rows, key=lambda r: rank[r["case_id"]]),
                       sorted(self.failed, key=lambda r: rank[r["case_id"]]), self.resumed)


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """While inside, SIGTERM raises `Terminated` in the main thread (nothing is changed off it)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_term(signum: int, frame: object) -> None:
        raise Terminated

    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run_cases(cases: Sequence[Case], worker: Worker, store: CaseStore, pool: Pool,
              progress: Progress | None = None) -> Outcome:
    """Run every case not yet stored with a result; each row goes to the store as it finishes.

    A case whose worker raises, returns a NaN or infinite number, or lacks a result column is stored as
    failed with its error, and the others go on. A worker process that dies is replaced; the cases it may
    have been running are run again one at a time, and the one that kills its worker alone is failed.
    On KeyboardInterrupt or SIGTERM every worker is stopped, the store is marked incomplete and the
    interrupt is raised again (a tool then exits 130).

    Args:
        cases: what to run; ids must be unique.
        worker: a module-level function (picklable) mapping a case to a flat dict of results.
        store: opened with `store.open(...)`; rows of cases already done there are kept.
        pool: from `open_pool`, or any `Pool`.
        progress: called with (finished, to run) after each case of this session, and in between with the
            running cases' fractions added when the worker takes a `progress` argument (case_progress.py).
    """
    by_id = {c.id: c for c in cases}
    if len(by_id) != len(cases):
        raise ValueError("two cases are identical (same scenario values and labels)")
    done = store.done_ids()
    todo = [c for c in cases if c.id not in done]
    counts = {"total": len(cases), "resumed": len(cases) - len(todo)}
    store.mark(RUNNING, **counts, **_tally(store, by_id))
    try:
        with sigterm_as_interrupt():
            _drive(todo, worker, store, pool, progress)
    except BaseException:
        pool.stop()
        store.mark(INCOMPLETE, **counts, **_tally(store, by_id))
        raise
    tally = _tally(store, by_id)
    store.mark(COMPLETE if tally["failed"] == 0 else INCOMPLETE, **counts, **tally)
    rows = [store.rows[c.id] for c in cases if store.rows[c.id]["status"] == STATUS_OK]
    failed = [store.rows[c.id] for c in cases if store.rows[c.id]["status"] != STATUS_OK]
    return Outcome(rows=rows, failed=failed, resumed=counts["resumed"])


def _tally(store: CaseStore, by_id: Mapping[str, Case]) -> dict[str, int]:
    status = [store.rows[cid]["status"] if cid in store.rows else None for cid in by_id]
    return {"ok": status.count(STATUS_OK), "failed": status.count(STATUS_FAILED), "missing": status.count(None)}


@dataclass(frozen=True)
class _Ran:
    """What a case left where it ran: its result or its error, and how long it took there (not counting the
    time it waited queued behind another case)."""

    result: Mapping[str, Any] | None
    error: str | None
    elapsed_s: float


def _timed(fn: Callable[[Case], Mapping[str, Any]], case: Case) -> _Ran:
    """fn(case) as a _Ran (module level: picklable in a partial); an exception becomes its error."""
    started = time.monotonic()
    try:
        return _Ran(fn(case), None, time.monotonic() - started)
    except Exception as exc:  # noqa: BLE001 - the case failed; the runner records it
        return _Ran(None, f"{type(exc).__name__}: {exc}", time.monotonic() - started)


def _drive(todo: Sequence[Case], worker: Worker, store: CaseStore, pool: Pool, progress: Progress | None) -> None:
    """Keep pool.slots cases in flight, and the pool's `queued_ahead` more queued behind them; suspects of a dead
    worker run alone."""
    capacity = pool.slots + getattr(pool, "queued_ahead", 0)
    queue, suspects = deque(todo), deque()
    in_flight: dict[Future, tuple[Case, bool, float]] = {}
    finished = 0
    # fractions only for a progress line that takes them (api callers' callbacks get whole counts)
    fractional = getattr(progress, "takes_fractions", False) and takes_progress(worker)
    channel = getattr(pool, "progress_channel", "none") if fractional else "none"
    folder = ProgressFolder() if channel == "files" else None

    def report() -> None:
        """Finished cases plus what the running ones report: it only grows (a file lags its case)."""
        if folder is None:
            progress(finished, len(todo))
        else:
            progress(finished + folder.fraction(c.id for c, _, _ in in_flight.values()), len(todo))

    def task(case: Case) -> Callable[[Case], _Ran]:
        """The worker, timed where it runs, reporting its case's fraction done through the pool's channel."""
        if folder is not None:
            return partial(_timed, partial(report_to, worker, folder.reporter(case.id)))
        if channel == "call":  # runs in this process, inside submit
            return partial(_timed, partial(report_to, worker, lambda f: progress(finished + f, len(todo))))
        return partial(_timed, worker)

    def record(case: Case, elapsed_s: float, result: Mapping[str, Any] | None, error: str | None) -> None:
        nonlocal finished
        row: dict[str, Any] = {"case_id": case.id, **case.labels, "elapsed_s": round(elapsed_s, 3)}
        if error is None and result is not None:
            error = _result_error(result, store.result_columns)
        if error is None and result is not None:
            row.update({k: result[k] for k in store.result_columns})
            row["status"] = STATUS_OK
        else:
            row.update({"status": STATUS_FAILED, "error": error})
        store.add(row)
        finished += 1
        if folder is not None:
            folder.forget(case.id)
        if progress:
            report()

    def settle(fut: Future) -> bool:
        """Record a finished case, or hold it as a suspect when its pool broke (then True)."""
        case, alone, submitted = in_flight.pop(fut)
        exc = fut.exception()
        if isinstance(exc, BrokenExecutor):
            if alone:
                record(case, time.monotonic() - submitted, None,
                       f"{WorkerDiedError.__name__}: its worker process died running it")
            else:
                suspects.append(case)
            return True
        if exc is not None:  # raised outside the worker (the case or its result could not be sent, say)
            record(case, time.monotonic() - submitted, None, f"{type(exc).__name__}: {exc}")
        else:
            ran = fut.result()
            record(case, ran.elapsed_s, ran.result, ran.error)
        return False

    def fill() -> bool:
        """Submit up to capacity cases (one alone while there are suspects); False when the pool is broken."""
        while (suspects and not in_flight) or (not suspects and queue and len(in_flight) < capacity):
            alone = bool(suspects)
            case = (suspects if alone else queue).popleft()
            try:
                in_flight[pool.submit(task(case), case)] = (case, alone, time.monotonic())
            except BrokenExecutor:  # a worker died since the last look: the case never started
                (suspects if alone else queue).appendleft(case)
                return False
        return True

    try:
        while queue or suspects or in_flight:
            broken = not fill()
            if not broken:
                ready, _ = wait(list(in_flight), timeout=POLL_S if folder else None, return_when=FIRST_COMPLETED)
                if not ready and folder is not None:
                    report()
                broken = any([settle(fut) for fut in ready])  # a list: settle every finished future
            if broken:
                for fut in wait(list(in_flight)).done:  # the rest of a broken pool fails at once
                    settle(fut)
                pool.recover()
                if hasattr(progress, "note"):  # a worker killed (by the OOM killer, say) is said, not only survived
                    progress.note(f"a worker process died; the {len(suspects)} case(s) it may have been running "
                                  "run again, one at a time (a case that kills its worker alone is stored as "
                                  "failed)" if suspects else "a worker process died; it is replaced")
    finally:
        if folder is not None:
            folder.close()


def _result_error(result: Mapping[str, Any], columns: Sequence[str]) -> str | None:
    """Why a worker's result cannot be stored (a missing column, a NaN or inf), or None."""
    missing = [k for k in columns if k not in result]
    if missing:
        return f"ResultError: the worker returned no {', '.join(missing)}"
    bad = check_finite({k: result[k] for k in columns})
    return f"SolverError: result {bad} is not a finite number" if bad else None
