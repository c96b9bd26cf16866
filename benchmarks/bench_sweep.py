#!/usr/bin/env python3
"""Sweep scaling: the wall time of the same user command, `trainbridge sweep ... --workers 1` against
`--workers 2`, each a fresh process, interleaved so that both see the same background load.

Target (issue 11): 2 workers >= 1.8x one worker, start-up included: the ratio is of whole command wall times.
Each run is split from the inside (the command runs with its worker wrapped to note when each case started
and ended, in this module's `timed_metrics`): before the cases (imports, validation, the pool's start: for 2
workers the fork server's imports and warm-up), the cases (first start to last end), after them (sweep.csv,
summary, plots), the time workers wait between one case and the next (the parent stores the row, then
submits), and how long the first worker to finish waits for the last (idle at the end). Medians over the
pairs, with the load average of each run. Then a 2-worker local Dask cluster against the local pool on
the same cases (each on a pool already started).

The machine is shared, and what slows the 2-worker cases is time spent waiting for a CPU, not slower work
(measured, docs/performance.md): each case's CPU time is the same on 1 and 2 workers, and its wall time
beyond that is its wait on the kernel's run queue. So each run also prints how long its cases waited for a
CPU (/proc/thread-self/schedstat) and how much CPU the machine's other processes took during it (/proc/stat
less this command's processes), and each pair starts once the others leave the machine quiet (or after
QUIET_WAIT_S, said so): a ratio is read against the others' share of its runs, and the target is judged on
the pairs the others left quiet (scaling()).
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from targets import state  # benchmarks/targets.py: the script's folder is on sys.path

REPEATS = 3
QUIET_CORES = 0.15  # a pair starts when the other processes use less than this many cores (over QUIET_WINDOW_S)
QUIET_WINDOW_S = 2.0
QUIET_WAIT_S = 60.0  # then it starts anyway, and says so
QUIET_RUN_CORES = 0.1  # a pair ran on a quiet machine when the others used less than this during both its runs
EXTRA_PAIRS = 2  # pairs beyond REPEATS while fewer than REPEATS of them were quiet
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


def busy_cpu_s() -> float:
    """CPU seconds the whole machine has spent busy since boot (/proc/stat: every state but idle and iowait)."""
    with open("/proc/stat") as f:
        ticks = [int(v) for v in f.readline().split()[1:9]]
    return (sum(ticks) - ticks[3] - ticks[4]) / os.sysconf("SC_CLK_TCK")


def children_cpu_s() -> float:
    """CPU seconds of this process's children that have been waited for (and of their waited-for children)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_queue_wait_s() -> float:
    """Seconds this thread has waited on a run queue for a CPU (its schedstat's second field, in ns)."""
    with open("/proc/thread-self/schedstat") as f:
        return int(f.read().split()[1]) / 1e9


def process_cpu_s(pid: int) -> float:
    """CPU seconds of a live process itself, its children not counted (/proc/PID/stat utime + stime)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def timed_metrics(case, progress=None):  # noqa: ANN001, ANN201 - the runner's worker signature
    """scenario_metrics, noting the case's start and end (wall clock, pid), its CPU time and its wait for a CPU,
    and its process's parent's CPU so far (a forked worker's parent is the fork server) in a file of its own."""
    from trainbridge_ros.runner import scenario_metrics

    start, cpu, waited = time.time(), time.thread_time(), run_queue_wait_s()
    result = scenario_metrics(case, progress)
    note = {"start": start, "end": time.time(), "pid": os.getpid(), "cpu": time.thread_time() - cpu,
            "waited": run_queue_wait_s() - waited, "parent_cpu": process_cpu_s(os.getppid())}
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
        busy, reaped, t0 = busy_cpu_s(), children_cpu_s(), time.time()
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _, stderr = proc.communicate()
        end, busy, own = time.time(), busy_cpu_s() - busy, children_cpu_s() - reaped
        if proc.returncode != 0:
            raise RuntimeError(f"sweep exited {proc.returncode}: {stderr[-2000:]}")
        notes = [json.loads(p.read_text()) for p in times.iterdir()]
        rows = (Path(tmp) / "out" / "sweep.csv").read_text()
    first, last = min(n["start"] for n in notes), max(n["end"] for n in notes)
    by_worker = [sorted((n["start"], n["end"]) for n in notes if n["pid"] == pid) for pid in {n["pid"] for n in notes}]
    between = sum(b[0] - a[1] for spans in by_worker for a, b in zip(spans[:-1], spans[1:], strict=True))
    # this command's CPU: its own process (with the cases of one worker), the forked workers' cases, their server
    forked = [n for n in notes if n["pid"] != proc.pid]
    ours = own + sum(n["cpu"] for n in forked) + max((n["parent_cpu"] for n in forked), default=0.0)
    return {"wall": end - t0, "before": first - t0, "cases": last - first, "after": end - last,
            "idle_at_end": last - min(spans[-1][1] for spans in by_worker), "between": between,
            "case_sum": sum(n["end"] - n["start"] for n in notes), "case_cpu": sum(n["cpu"] for n in notes),
            "waited": sum(n["waited"] for n in notes), "others": max(busy - ours, 0.0) / (end - t0),
            "load": load, "rows": rows}


def wait_for_quiet() -> str:
    """Wait until the machine's other processes use less than QUIET_CORES (at most QUIET_WAIT_S); what it found."""
    t0 = time.time()
    while True:
        busy = busy_cpu_s()
        time.sleep(QUIET_WINDOW_S)
        cores = (busy_cpu_s() - busy) / QUIET_WINDOW_S
        waited = time.time() - t0
        if cores < QUIET_CORES or waited >= QUIET_WAIT_S:
            quiet = "quiet" if cores < QUIET_CORES else "NOT quiet"
            return f"{quiet} after {waited:.0f} s (others {cores:.2f} cores)"


def report(label: str, runs: list[dict[str, float]]) -> float:
    med = {k: statistics.median(r[k] for r in runs) for k in ("wall", "before", "cases", "after", "idle_at_end",
                                                               "between", "case_sum", "case_cpu", "waited")}
    loads = ", ".join(format(r["load"], ".1f") for r in runs)
    others = ", ".join(format(r["others"], ".2f") for r in runs)
    print(f"  {label:<10} wall {med['wall']:6.2f} s (min {min(r['wall'] for r in runs):.2f}, max "
          f"{max(r['wall'] for r in runs):.2f}) = before the cases {med['before']:.2f} + cases {med['cases']:.2f} "
          f"+ after {med['after']:.2f}; sum of case times {med['case_sum']:.2f} s = their CPU {med['case_cpu']:.2f} + "
          f"their wait for a CPU {med['waited']:.2f} (+ the rest); workers idle between cases "
          f"{med['between']:.2f} s in all, at the end {med['idle_at_end']:.2f} s; load averages {loads}; other "
          f"processes' CPU during each run (cores) {others}")
    return med["wall"]


def scaling(label: str, args: list[str]) -> None:
    """Interleaved pairs of the command with 1 and 2 workers; states the 1.8x target for this sweep.

    REPEATS pairs, then up to EXTRA_PAIRS more while fewer than REPEATS ran on a quiet machine (the others below
    QUIET_RUN_CORES in both runs). Every pair is printed; the target is judged on the quiet pairs when there are
    REPEATS of them (the others' share of the machine is not the code's), else on all pairs.
    """
    runs: dict[int, list[dict[str, float]]] = {1: [], 2: []}
    gates = []

    def quiet_pairs() -> list[int]:
        return [i for i, (a, b) in enumerate(zip(runs[1], runs[2], strict=True))
                if max(a["others"], b["others"]) < QUIET_RUN_CORES]

    while len(gates) < REPEATS or (len(quiet_pairs()) < REPEATS and len(gates) < REPEATS + EXTRA_PAIRS):
        gates.append(wait_for_quiet())
        for workers in runs:  # interleaved
            runs[workers].append(one_run(args, workers))
    print(f"{label}: `trainbridge sweep {' '.join(args)} --workers N`, {len(gates)} interleaved pairs, medians (each "
          f"pair started {'; '.join(gates)}):")
    one = report("1 worker", runs[1])
    two = report("2 workers", runs[2])
    ratios = [a["wall"] / b["wall"] for a, b in zip(runs[1], runs[2], strict=True)]
    same = len({r["rows"] for r in runs[1] + runs[2]}) == 1
    pairs = ", ".join(f"{q:.2f} (others {a['others']:.2f}/{b['others']:.2f})"
                      for q, a, b in zip(ratios, runs[1], runs[2], strict=True))
    quiet = quiet_pairs()
    quiet_ratio = (statistics.median(runs[1][i]["wall"] for i in quiet)
                   / statistics.median(runs[2][i]["wall"] for i in quiet)) if quiet else float("nan")
    print(f"  2 workers / 1 worker (wall of the command): {one / two:.2f}x (pairs {pairs}, others in cores; target >= "
          f"{TARGET}x); {len(quiet)} pairs with the others below {QUIET_RUN_CORES} cores in both runs"
          + (f": {quiet_ratio:.2f}x" if quiet else "") + f"; identical sweep.csv in every run: {same}")
    loads = [r["load"] for r in runs[1] + runs[2]]
    others = [r["others"] for r in runs[1] + runs[2]]
    judged = quiet_ratio if len(quiet) >= REPEATS else one / two
    measured = (f"{one / two:.2f}x over {len(gates)} pairs ({min(ratios):.2f}-{max(ratios):.2f}, load averages "
                f"{min(loads):.1f}-{max(loads):.1f}, other processes {min(others):.2f}-{max(others):.2f} cores); "
                + (f"{quiet_ratio:.2f}x over the {len(quiet)} quiet pairs" if len(quiet) >= REPEATS else
                   f"only {len(quiet)} quiet pairs: judged on all")
                + ("" if same else "; sweep.csv differs between runs"))
    state(f"sweep: 2 workers >= {TARGET}x one, {label.split(',')[0]}", measured, judged >= TARGET and same)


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
