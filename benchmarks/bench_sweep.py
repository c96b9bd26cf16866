#!/usr/bin/env python3
"""Sweep scaling: the wall time of the same user command, `trainbridge sweep ... --workers 1` against
`--workers 2`, each a fresh process, interleaved so that both see the same background load.

Target (issue 11): 2 workers >= 1.8x one worker, start-up included: the ratio is of whole command wall times.
Each run is split from the inside (the command runs with its worker wrapped to note when each case started
and ended, in this module's `timed_metrics`): before the cases (imports, validation, the pool's start: for 2
workers the fork server's imports and warm-up), the cases (first start to last end), after them (sweep.csv,
summary, plots), the time workers wait between one case and the next (the parent stores the row, then
submits), and how long the first worker to finish waits for the last (idle at the end). Medians over
REPEATS, with the load average of each run. Then a 2-worker local Dask cluster against the local pool on
the same cases (each on a pool already started).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from targets import state  # benchmarks/targets.py: the script's folder is on sys.path

REPEATS = 3
TARGET = 1.8  # 2 workers against 1, wall time of the same command (issue 11)
BENCH_DIR = Path(__file__).resolve().parent
TIMES_VAR = "TRAINBRIDGE_BENCH_CASE_TIMES"  # folder where timed_metrics notes each case's start and end
# what a user runs: the paper case over the CLI's default speeds, and a longer train over fewer speeds
SWEEPS = {
    "paper case, 2 cars, --speeds 20:400:10 (39 speeds)": ["--speeds", "20:400:10"],
    "4 cars, 120 m approach and exit, --speeds 120:400:20 (15 speeds)": [
        "--speeds", "120:400:20", "--set", "train.n_cars=4", "--set", "track.approach_length_m=120",
        "--set", "track.exit_length_m=120"],
}


def timed_metrics(case, progress=None):  # noqa: ANN001, ANN201 - the runner's worker signature
    """scenario_metrics, noting the case's start and end (wall clock, pid) in a file of its own."""
    from trainbridge_ros.runner import scenario_metrics

    start = time.time()
    result = scenario_metrics(case, progress)
    note = {"start": start, "end": time.time(), "pid": os.getpid()}
    (Path(os.environ[TIMES_VAR]) / f"{case.id}.json").write_text(json.dumps(note))
    return result


def child(argv: list[str]) -> int:
    """The sweep command itself (tools/cli.py), its worker wrapped by timed_metrics."""
    from trainbridge_ros.tools import cli

    cli.start_pool_server("sweep", argv)  # what cli.main does first: the fork server starts before the imports
    from trainbridge_ros.tools import sweep

    sweep.scenario_metrics = timed_metrics  # by module name (bench_sweep), so the workers can import it
    sys.argv = ["trainbridge", "sweep", *argv]
    return cli.main()  # as the console script calls it (finds the fork server running)


def one_run(args: list[str], workers: int) -> dict[str, float]:
    """Wall time of one sweep command and its phases (s)."""
    with tempfile.TemporaryDirectory() as tmp:
        times = Path(tmp) / "times"
        times.mkdir()
        env = {**os.environ, TIMES_VAR: str(times), "PYTHONPATH": str(BENCH_DIR)}
        cmd = [sys.executable, "-c", "import sys, bench_sweep; sys.exit(bench_sweep.child(sys.argv[1:]))",
               *args, "--out", str(Path(tmp) / "out"), "--workers", str(workers)]
        load = os.getloadavg()[0]
        t0 = time.time()
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
        end = time.time()
        if proc.returncode != 0:
            raise RuntimeError(f"sweep exited {proc.returncode}: {proc.stderr[-2000:]}")
        notes = [json.loads(p.read_text()) for p in times.iterdir()]
        rows = (Path(tmp) / "out" / "sweep.csv").read_text()
    first, last = min(n["start"] for n in notes), max(n["end"] for n in notes)
    by_worker = [sorted((n["start"], n["end"]) for n in notes if n["pid"] == pid) for pid in {n["pid"] for n in notes}]
    between = sum(b[0] - a[1] for spans in by_worker for a, b in zip(spans[:-1], spans[1:], strict=True))
    return {"wall": end - t0, "before": first - t0, "cases": last - first, "after": end - last,
            "idle_at_end": last - min(spans[-1][1] for spans in by_worker), "between": between,
            "case_sum": sum(n["end"] - n["start"] for n in notes), "load": load, "rows": rows}


def report(label: str, runs: list[dict[str, float]]) -> float:
    med = {k: statistics.median(r[k] for r in runs) for k in ("wall", "before", "cases", "after", "idle_at_end",
                                                               "between", "case_sum")}
    loads = ", ".join(format(r["load"], ".1f") for r in runs)
    print(f"  {label:<10} wall {med['wall']:6.2f} s (min {min(r['wall'] for r in runs):.2f}, max "
          f"{max(r['wall'] for r in runs):.2f}) = before the cases {med['before']:.2f} + cases {med['cases']:.2f} "
          f"+ after {med['after']:.2f}; sum of case times {med['case_sum']:.2f} s, workers idle between cases "
          f"{med['between']:.2f} s in all, at the end {med['idle_at_end']:.2f} s; load averages {loads}")
    return med["wall"]


def scaling(label: str, args: list[str]) -> None:
    """Interleaved pairs of the command with 1 and 2 workers; states the 1.8x target for this sweep."""
    runs: dict[int, list[dict[str, float]]] = {1: [], 2: []}
    for _ in range(REPEATS):  # interleaved
        for workers in runs:
            runs[workers].append(one_run(args, workers))
    print(f"{label}: `trainbridge sweep {' '.join(args)} --workers N`, median of {REPEATS} (interleaved):")
    one = report("1 worker", runs[1])
    two = report("2 workers", runs[2])
    ratios = [a["wall"] / b["wall"] for a, b in zip(runs[1], runs[2], strict=True)]
    same = len({r["rows"] for r in runs[1] + runs[2]}) == 1
    print(f"  2 workers / 1 worker (wall of the command): {one / two:.2f}x (pairs {min(ratios):.2f}-"
          f"{max(ratios):.2f}; target >= {TARGET}x); identical sweep.csv in every run: {same}")
    loads = [r["load"] for r in runs[1] + runs[2]]
    measured = f"{one / two:.2f}x (pairs {min(ratios):.2f}-{max(ratios):.2f}, load averages {min(loads):.1f}-" \
               f"{max(loads):.1f})" + ("" if same else "; sweep.csv differs between runs")
    state(f"sweep: 2 workers >= {TARGET}x one, {label.split(',')[0]}", measured, one / two >= TARGET and same)


def started_worker(_: object) -> int:
    """Hold a worker a moment so that each worker of the pool gets one (so every worker has started)."""
    time.sleep(0.5)
    return os.getpid()


def timed_on(open_pool, cases) -> tuple[float, list[dict]]:  # noqa: ANN001
    """Wall time of the cases on a pool whose workers have started, and their rows."""
    from trainbridge_ros.runner import CaseStore, run_cases, scenario_metrics
    from trainbridge_ros.runner.workers import METRIC_COLUMNS

    with tempfile.TemporaryDirectory() as tmp:
        store = CaseStore(tmp)
        store.open(["speed_kmh"], METRIC_COLUMNS, {"tool": "bench"}, resume=False)
        with open_pool() as pool:
            for fut in [pool.submit(started_worker, None) for _ in range(pool.slots)]:
                fut.result()
            t0 = time.perf_counter()
            outcome = run_cases(cases, scenario_metrics, store, pool)
            wall = time.perf_counter() - t0
    assert outcome.complete, outcome.failed
    return wall, [{k: r[k] for k in METRIC_COLUMNS} for r in outcome.rows]


def dask_against_local() -> None:
    try:
        from distributed import LocalCluster
    except ImportError:
        print("dask: distributed not installed, skipped")
        return
    from trainbridge_ros import api
    from trainbridge_ros.runner import DaskPool, LocalPool, warm_solver_cache

    warm_solver_cache()
    cases = api.speed_cases(api.load("single_span"), [float(v) for v in range(150, 391, 16)])
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        dask, local = [], []
        for _ in range(REPEATS):
            wall, rows_dask = timed_on(lambda: DaskPool(cluster.scheduler_address, warm_solver_cache), cases)
            dask.append(wall)
            wall, rows_local = timed_on(lambda: LocalPool(2, warm_solver_cache), cases)
            local.append(wall)
    print(f"2-worker local Dask cluster against 2 local workers, {len(cases)} single-span speeds on started pools, "
          f"median of {REPEATS}: {statistics.median(dask):.2f} s against {statistics.median(local):.2f} s = "
          f"{statistics.median(dask) / statistics.median(local):.2f}x the time (target <= 1.10); identical rows: "
          f"{rows_dask == rows_local}; load average {os.getloadavg()[0]:.1f}")


def main() -> None:
    print(f"sweep scaling on {os.cpu_count()} cores, load average at start {os.getloadavg()[0]:.1f}")
    for label, args in SWEEPS.items():
        scaling(label, args)
    dask_against_local()


if __name__ == "__main__":
    main()
