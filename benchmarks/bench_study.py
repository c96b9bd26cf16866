#!/usr/bin/env python3
"""Study throughput: cases per second of the worked example (single span, one speed) on 1 and 2 local
workers and on a 2-worker local Dask cluster, the ratios against the runs measured alongside them, and the
time a 2,000-case study of the worked example would take at the measured pace.

Targets (issue 13): 2 workers >= 1.8x one; Dask <= 10 % slower than the 2-worker local pool; 2,000 cases
within 30 min. Each figure is the median of REPEATS runs of the same CASES cases on a pool already started
and warmed by one case per worker (a study of thousands of cases starts its pool once; with a handful of
cases, spawning the workers would dominate the figure).
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from targets import state  # benchmarks/targets.py: the script's folder is on sys.path

from trainbridge_ros.runner import CaseStore, DaskPool, LocalPool, Pool, run_cases, scenario_metrics, warm_solver_cache
from trainbridge_ros.runner.workers import METRIC_COLUMNS
from trainbridge_ros.study import cases, label_columns, load_spec

SPEC = Path(__file__).resolve().parents[1] / "examples" / "study_open_assumptions.yaml"
CASES = 24
REPEATS = 3
STUDY_SIZE = 2000


def pace(make_pool: Callable[[], Pool]) -> tuple[float, list[dict]]:
    """Median cases per second over REPEATS fresh pools, and the rows of the last run."""
    spec = load_spec(SPEC)
    every = cases(spec)
    todo = every[:CASES]
    walls, rows = [], []
    for _ in range(REPEATS):
        with tempfile.TemporaryDirectory() as tmp, make_pool() as pool:
            warm = CaseStore(Path(tmp) / "warm")
            warm.open(label_columns(spec), METRIC_COLUMNS, {"tool": "bench_study"}, resume=False)
            run_cases(every[-pool.slots:], scenario_metrics, warm, pool)  # start and warm every worker
            store = CaseStore(tmp)
            store.open(label_columns(spec), METRIC_COLUMNS, {"tool": "bench_study"}, resume=False)
            start = time.perf_counter()
            outcome = run_cases(todo, scenario_metrics, store, pool)
            walls.append(time.perf_counter() - start)
        if not outcome.complete:
            raise RuntimeError(f"bench_study: {len(outcome.failed)} cases failed: {outcome.failed[0]['error']}")
        rows = [{k: r[k] for k in METRIC_COLUMNS} for r in outcome.rows]
    return CASES / statistics.median(walls), rows


def main() -> None:
    warm_solver_cache()
    print(f"study throughput: {CASES} cases of {SPEC.name}, median of {REPEATS} runs on warm pools; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    one, rows = pace(lambda: LocalPool(1))
    two, rows_two = pace(lambda: LocalPool(2))
    print(f"  1 local worker:   {one:.3f} cases/s")
    print(f"  2 local workers:  {two:.3f} cases/s -> {two / one:.2f}x one worker (target >= 1.8x); "
          f"identical rows: {rows_two == rows}")
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        dask, rows_dask = pace(lambda: DaskPool(cluster.scheduler_address))
    print(f"  2 Dask workers:   {dask:.3f} cases/s -> overhead {100 * (two / dask - 1):+.1f} % against 2 local "
          f"workers (target <= 10 %); identical rows: {rows_dask == rows}")
    print(f"  {STUDY_SIZE:,} cases at the 2-local-worker pace: {STUDY_SIZE / two / 60:.1f} min (target <= 30 min); "
          f"on Dask: {STUDY_SIZE / dask / 60:.1f} min")
    state("study: 2 local workers >= 1.8x one", f"{two / one:.2f}x", two / one >= 1.8)
    state("study: Dask overhead <= 10 % of 2 local workers", f"{100 * (two / dask - 1):+.1f} %", two / dask - 1 <= 0.10)
    state(f"study: {STUDY_SIZE:,} cases <= 30 min", f"{STUDY_SIZE / two / 60:.1f} min", STUDY_SIZE / two / 60 <= 30)


if __name__ == "__main__":
    main()
