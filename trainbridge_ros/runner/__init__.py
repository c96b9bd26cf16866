"""The study runner: every many-run tool (sweep, study, assess) runs its cases through here.

Progress, per-case storage, resume, fault isolation and a clean stop are written once, in this package;
a tool only says what its cases are and what one case computes. It imports nothing of ROS (docs/design.md,
layers).

How a tool uses it::

    from trainbridge_ros.runner import Case, CaseStore, open_pool, run_cases, scenario_metrics, warm_solver_cache

    base = api.load("single_span")                               # ConfigError on bad input, before any work
    cases = [Case.from_scenario(base, {"train.speed_kmh": v}, labels={"speed_kmh": v}) for v in speeds]
    store = CaseStore(out_dir, "cases")                          # out_dir/cases.csv + out_dir/cases.state.json
    with open_pool(args.workers, args.scheduler, len(cases), warm_up=warm_solver_cache) as pool:
        store.open(labels=["speed_kmh"], results=METRIC_COLUMNS,   # StoreError: --resume on another run's store
                   fingerprint={"tool": "sweep", "scenario": dict(base.values)}, resume=args.resume)
        outcome = run_cases(cases, scenario_metrics, store, pool, progress=Progress("sweep", len(cases)))
    outcome.rows     # finished rows in case order: case_id, status, error, elapsed_s, labels..., results...
    outcome.failed   # rows of cases that failed, each with its error; outcome.complete is `not failed`

- A **case** is a `Case`: the full validated scenario values plus labels (the columns that name its row);
  `case.id` is a stable hash of both. The worker is a module-level function `Case -> dict` (picklable);
  `scenario_metrics` is the standard one (one monolithic pass, every number checked finite).
- The **store** appends each finished row to a CSV as it finishes (flushed, fsynced; a torn last line is
  dropped on reopen) and keeps `running / incomplete / complete` in its state file. With `resume=True`
  the cases already stored with a result are skipped; a store of a different fingerprint is refused
  (StoreError).
- A worker that takes a `progress` keyword (as `scenario_metrics` does) reports its case's fraction done, so a
  progress line with `takes_fractions` moves during long cases (`case_progress.py`); others get whole counts.
- A case that raises, returns NaN/inf or lacks a result column is stored as failed and the others go on;
  a worker process that dies is replaced and its suspects rerun alone.
- **Pools**: `open_pool(workers)` is a process pool forked from a fork server (trainbridge_ros/fork_server.py) with one
  BLAS thread per worker, dying with the parent and ignoring Ctrl-C (the parent stops it); one worker runs
  inline, BLAS held to one thread too. `warm_up` runs once, in the fork server, while the parent goes on:
  the workers are forked with the package imported and the compiled core loaded (a cold numba cache is
  compiled once). The fork server runs the main script again: a script must open a local pool under its
  `if __name__ == "__main__":` guard (UnguardedMainError otherwise). `open_pool(scheduler=ADDRESS)` uses a
  Dask cluster through `distributed.Client(ADDRESS)` (SchedulerUnreachableError, an OSError, when it cannot
  connect); there `warm_up` runs in the parent and on every worker. Any `concurrent.futures.Executor` fits
  through `ExecutorPool(executor, slots)`.
- **Ctrl-C / SIGTERM** inside `run_cases`: every local worker is ended, the store is marked
  `incomplete`, and KeyboardInterrupt (`Terminated` for SIGTERM) propagates: exit 130.
"""

from .case import Case
from .errors import SchedulerUnreachableError, StoreError, UnguardedMainError, WorkerDiedError
from .pools import DaskPool, ExecutorPool, InlinePool, LocalPool, Pool, open_pool
from .run import Outcome, Terminated, run_cases
from .store import COMPLETE, INCOMPLETE, RUNNING, STATUS_FAILED, STATUS_OK, CaseStore
from .workers import scenario_metrics, warm_solver_cache

__all__ = ["Case", "CaseStore", "Outcome", "Pool", "InlinePool", "LocalPool", "DaskPool", "ExecutorPool",
           "open_pool", "run_cases", "scenario_metrics", "warm_solver_cache", "StoreError", "WorkerDiedError",
           "UnguardedMainError", "SchedulerUnreachableError", "Terminated", "RUNNING", "INCOMPLETE", "COMPLETE",
           "STATUS_OK", "STATUS_FAILED"]
