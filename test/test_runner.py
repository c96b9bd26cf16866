"""The study runner: stable case ids, the per-case store and resume, fault isolation, BLAS pinning, a clean
stop on SIGTERM, and identical results inline, on a local pool and on a Dask cluster."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path

import pytest
from fixtures.runner_workers import COLUMNS, slow_steps, square, toy_cases
from process_helpers import descendants, wait_gone

from trainbridge_ros import api, fork_server
from trainbridge_ros.fork_server import BLAS_THREAD_VARS
from trainbridge_ros.runner import (
    COMPLETE,
    INCOMPLETE,
    Case,
    CaseStore,
    ExecutorPool,
    InlinePool,
    LocalPool,
    StoreError,
    open_pool,
    run_cases,
    scenario_metrics,
    warm_solver_cache,
)
from trainbridge_ros.runner.order import balanced_order, finish_time, speed_order
from trainbridge_ros.runner.workers import METRIC_COLUMNS
from trainbridge_ros.tools import cli

FIXTURE = Path(__file__).parent / "fixtures" / "runner_workers.py"


def open_store(folder: Path, resume: bool = False) -> CaseStore:
    store = CaseStore(folder)
    store.open(["x"], COLUMNS, {"tool": "toy"}, resume=resume)
    return store


def state(folder: Path) -> dict:
    return json.loads((folder / "cases.state.json").read_text())


def test_case_id_is_stable_and_follows_every_input():
    sc = api.load("single_span")
    a = Case.from_scenario(sc, {"train.speed_kmh": 250.0}, labels={"speed_kmh": 250.0})
    b = Case(values=dict(reversed(list(a.values.items()))), labels=a.labels)  # same content, other key order
    assert a.id == b.id and len(a.id) == 16
    assert Case.from_scenario(sc, {"train.speed_kmh": 250.0000001}, labels={"speed_kmh": 250.0}).id != a.id
    assert Case(values=a.values, labels={"speed_kmh": 251.0}).id != a.id
    with pytest.raises(api.ConfigError, match="train.speed_kmh"):
        Case.from_scenario(sc, {"train.speed_kmh": 900.0})


def test_failed_cases_are_recorded_and_the_others_go_on(tmp_path):
    store = open_store(tmp_path)
    outcome = run_cases(toy_cases([1, 2, 3, 5]), square, store, InlinePool())
    assert [r["x"] for r in outcome.rows] == [1, 5] and [r["y"] for r in outcome.rows] == [1.0, 25.0]
    assert all(r["blas_threads"] == 1 and r["pid"] == os.getpid() for r in outcome.rows)  # inline, BLAS held to 1
    errors = {r["x"]: r["error"] for r in outcome.failed}
    assert errors[2] == "ValueError: x = 2 is refused by this worker"
    assert errors[3].startswith("SolverError: result y = nan is not a finite number")
    assert not outcome.complete
    assert state(tmp_path)["status"] == INCOMPLETE and state(tmp_path)["failed"] == 2


def test_resume_runs_only_missing_cases_and_drops_a_torn_line(tmp_path):
    cases = toy_cases([1, 5, 6, 7])
    run_cases(cases[:2], square, open_store(tmp_path), InlinePool())
    with open(tmp_path / "cases.csv", "a") as fh:
        fh.write(f"{cases[2].id},ok,,0.1,6,36.0")  # a crash in the middle of writing a row: no newline
    store = open_store(tmp_path, resume=True)
    assert store.done_ids() == {cases[0].id, cases[1].id}
    seen = []
    outcome = run_cases(cases, square, store, InlinePool(), progress=lambda done, total: seen.append((done, total)))
    assert outcome.resumed == 2 and seen == [(1, 2), (2, 2)]
    assert [r["y"] for r in outcome.rows] == [1.0, 25.0, 36.0, 49.0]
    assert state(tmp_path)["status"] == COMPLETE
    lines = (tmp_path / "cases.csv").read_text().splitlines()
    assert len(lines) == 5 and all(line.count(",") == len(lines[0].split(",")) - 1 for line in lines)


def test_any_concurrent_futures_executor_fits(tmp_path):
    with ThreadPoolExecutor(2) as executor, ExecutorPool(executor, 2) as pool:
        outcome = run_cases(toy_cases([5, 6, 7]), square, open_store(tmp_path), pool)
    assert [r["y"] for r in outcome.rows] == [25.0, 36.0, 49.0] and state(tmp_path)["status"] == COMPLETE


class QueuedAheadPool(ExecutorPool):
    """An executor pool that asks for one case queued behind its slots, as LocalPool does; notes how many of
    its cases were unfinished at each submit."""

    queued_ahead = 1

    def __init__(self, executor, slots: int) -> None:  # noqa: ANN001
        super().__init__(executor, slots)
        self.futures, self.unfinished = [], []

    def submit(self, fn, case):  # noqa: ANN001, ANN201
        self.unfinished.append(sum(not f.done() for f in self.futures) + 1)
        self.futures.append(super().submit(fn, case))
        return self.futures[-1]


def test_a_case_is_queued_behind_the_running_ones_and_timed_where_it_ran(tmp_path):
    """A worker that finishes takes the queued case at once instead of waiting for the parent to store the row
    and submit; that case's elapsed_s is its own run, not its wait behind the other."""
    assert LocalPool.queued_ahead == 1
    with ThreadPoolExecutor(1) as executor, QueuedAheadPool(executor, 1) as pool:
        outcome = run_cases(toy_cases([10, 1]), square, open_store(tmp_path), pool)  # x = 10 sleeps 0.5 s
    assert pool.unfinished == [1, 2]  # the second was submitted while the first ran on the one slot
    slow, quick = outcome.rows
    assert slow["elapsed_s"] >= 0.5 and quick["elapsed_s"] < slow["elapsed_s"] / 2, outcome.rows


def test_the_balanced_order_ends_the_workers_together_where_longest_first_does_not():
    """Costs 3, 3, 2, 2, 2 on 2 workers: longest first ends at 7 (3+2+2 beside 3+2), a best split at 6 (3+3 | 2+2+2)."""
    costs = [2.0, 3.0, 2.0, 3.0, 2.0]
    assert finish_time(sorted(costs, reverse=True), 2) == 7.0
    order = balanced_order(costs, 2)
    assert sorted(order) == [0, 1, 2, 3, 4] and finish_time([costs[i] for i in order], 2) == 6.0
    assert balanced_order(costs, 1) == [1, 3, 0, 2, 4]  # one worker: longest first
    assert balanced_order(costs, 2) == order  # the same cases, the same order


UNGUARDED_SWEEP = """from trainbridge_ros import api
rows = api.sweep(api.load("single_span"), [300.0, 310.0], workers=2)
"""
GUARDED_POOL = """import sys
from fixtures.runner_workers import COLUMNS, square, toy_cases
from trainbridge_ros.runner import CaseStore, LocalPool, run_cases


def main(folder):
    store = CaseStore(folder)
    store.open(["x"], COLUMNS, {"tool": "toy"}, resume=False)
    with LocalPool(2) as pool:
        print(len(run_cases(toy_cases([1, 5]), square, store, pool).rows))


if __name__ == "__main__":
    main(sys.argv[1])
"""


def test_a_script_asking_for_workers_outside_its_main_guard_gets_one_error_naming_the_guard(tmp_path):
    """The fork server runs the main script again: unguarded, every process failed with its own traceback and
    the sweep with WorkerDiedError. Now one error before any worker starts; under the guard the pool runs."""
    script = tmp_path / "my_sweep.py"
    script.write_text(UNGUARDED_SWEEP)
    run = subprocess.run([sys.executable, str(script)], env=FIXTURE_ENV, capture_output=True, text=True, timeout=120)
    assert run.returncode == 1, run.stderr
    assert run.stderr.count("Traceback") == 1 and "WorkerDiedError" not in run.stderr, run.stderr
    last = run.stderr.strip().splitlines()[-1]
    assert last.startswith("trainbridge_ros.fork_server.UnguardedMainError: ") and f"{script}, line 2" in last
    assert 'if __name__ == "__main__":' in last
    script.write_text(GUARDED_POOL)
    run = subprocess.run([sys.executable, str(script), str(tmp_path / "store")], env=FIXTURE_ENV, capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0 and run.stdout.strip() == "2", run.stderr


def test_resume_refuses_a_store_of_another_run(tmp_path):
    run_cases(toy_cases([1]), square, open_store(tmp_path), InlinePool())
    with pytest.raises(StoreError, match="different run .*tool"):
        CaseStore(tmp_path).open(["x"], COLUMNS, {"tool": "other"}, resume=True)


class NotedProgress:
    """A progress callable that keeps the runner's notes (tools/progress.Progress prints them)."""

    def __init__(self) -> None:
        self.notes: list[str] = []

    def __call__(self, done: float, total: int) -> None:
        pass

    def note(self, text: str) -> None:
        self.notes.append(text)


def test_local_pool_isolates_a_dying_worker_and_pins_blas(tmp_path):
    store = open_store(tmp_path)
    before = {k: os.environ.get(k) for k in BLAS_THREAD_VARS}
    progress = NotedProgress()
    with LocalPool(2) as pool:
        outcome = run_cases(toy_cases([1, 4, 5, 6], die=True), square, store, pool, progress=progress)
    assert [r["x"] for r in outcome.rows] == [1, 5, 6]
    # the death is said, not only survived (an OOM kill would otherwise go unseen): at least once, naming the rerun
    assert progress.notes and all("a worker process died" in n for n in progress.notes), progress.notes
    assert [r["x"] for r in outcome.failed] == [4] and "WorkerDiedError" in outcome.failed[0]["error"]
    assert all(r["blas_threads"] == 1 for r in outcome.rows)
    assert all(r["pid"] != os.getpid() for r in outcome.rows)
    assert {k: os.environ.get(k) for k in BLAS_THREAD_VARS} == before  # the parent's environment is restored


def test_a_killed_fork_server_is_started_again_pinned_and_the_cases_run(tmp_path):
    """Workers die with their fork server; the pool's recovery starts a new server with one BLAS thread (the one
    multiprocessing would start by itself on the next fork would have the parent's BLAS environment)."""
    with LocalPool(2) as pool:
        assert run_cases(toy_cases([1]), square, open_store(tmp_path / "a"), pool).complete
        server = fork_server._server_pid()
        os.kill(server, signal.SIGKILL)
        assert wait_gone({server}) == set()
        outcome = run_cases(toy_cases([5, 6, 7]), square, open_store(tmp_path / "b"), pool)
    assert fork_server._server_pid() != server
    assert [r["y"] for r in outcome.rows] == [25.0, 36.0, 49.0] and all(r["blas_threads"] == 1 for r in outcome.rows)


def test_workers_are_forked_with_the_compiled_core_loaded():
    """The pool's warm-up runs once, in the fork server: no worker loads (or compiles) the kernels itself."""
    code = "import fixtures.runner_workers as f; print(f.kernels_in_fresh_pool())"
    out = subprocess.run([sys.executable, "-c", code], env=FIXTURE_ENV, capture_output=True, text=True, timeout=300,
                         check=True).stdout
    counts = json.loads(out.strip().splitlines()[-1])
    assert len(counts) == 2 and all(n >= 1 for n in counts), counts


WARM_UP_PROBE = """import sys
from trainbridge_ros.model import core, variable_step
from trainbridge_ros.runner import workers
if sys.argv[1] == "cold":  # as if the cache had been empty or stale
    workers.core_compiled_here = lambda: True
workers.warm_solver_cache()
print(len(core.run_steps.signatures), len(variable_step.run_variable_steps.signatures), workers.core_compiled_here())
"""


@pytest.mark.parametrize(("cache", "expected"), [("warm", "1 0 False"), ("cold", "1 1 True")])
def test_the_warm_up_compiles_the_coarse_steps_only_when_the_cache_was_cold(cache, expected):
    """From the warm cache the set-up leaves, the warm-up loads the default solver only: the coarse-step kernels
    (0.15 s) load at a worker's first coarse case, off the 2-worker start; a cold cache is compiled whole, once."""
    out = subprocess.run([sys.executable, "-c", WARM_UP_PROBE, cache], capture_output=True, text=True, timeout=300,
                         check=True).stdout
    assert out.strip().splitlines()[-1] == expected


def test_a_kernel_compiled_rather_than_loaded_from_the_cache_is_seen(tmp_path):
    """core_compiled_here() tells a cold cache from a warm one (an empty NUMBA_CACHE_DIR: the kernel compiles)."""
    code = ("import numpy as np; from trainbridge_ros.model import core; from trainbridge_ros.runner import workers; "
            "before = workers.core_compiled_here(); "
            "core.band_solve(np.ones((2, 3)), np.ones(3), np.ones(3)); print(before, workers.core_compiled_here())")
    out = subprocess.run([sys.executable, "-c", code], env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)},
                         capture_output=True, text=True, timeout=300, check=True).stdout
    assert out.strip().splitlines()[-1] == "False True"


def test_the_command_line_starts_the_pool_server_only_for_a_local_pool_of_two_or_more(monkeypatch):
    started = []
    monkeypatch.setattr(fork_server, "start", started.append)
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    for args in (["--workers", "1"], ["--workers=1"], ["--scheduler", "tcp://h:8786"], ["--help"], ["--workers", "x"]):
        cli.start_pool_server("sweep", args)
    cli.start_pool_server("report", ["--workers", "2"])  # not a many-run verb
    assert started == []
    cli.start_pool_server("sweep", ["--speeds", "20:400:10"])  # default: one worker per core
    cli.start_pool_server("assess", ["--workers=3"])
    assert started == ["trainbridge_ros.runner.workers:warm_solver_cache", "trainbridge_ros.assessment:warm_up"]
    assert started[0] == fork_server.qualified_name(warm_solver_cache)  # the pool then finds it started with its own


class FractionLine:
    """A progress line that takes fractions (as tools/progress.Progress does): records what it is given."""

    takes_fractions = True

    def __init__(self) -> None:
        self.seen: list[tuple[float, int]] = []

    def __call__(self, done: float, total: int) -> None:
        self.seen.append((done, total))


@pytest.mark.parametrize("workers", [1, 2])
def test_progress_moves_during_long_cases_and_only_grows(tmp_path, workers):
    """A sweep of one long case printed nothing until it finished: the running cases' fractions now show."""
    line = FractionLine()
    # in worker processes a case that kills its worker after reporting half-way (the inline pool would die too)
    xs = [5, 6, 4] if workers > 1 else [5, 6]
    with (LocalPool(workers) if workers > 1 else InlinePool()) as pool:
        outcome = run_cases(toy_cases(xs, die=True), slow_steps, open_store(tmp_path), pool, progress=line)
    done = [d for d, _ in line.seen]
    assert [r["x"] for r in outcome.rows] == [5, 6] and len(outcome.failed) == len(xs) - 2
    assert any(0 < d < 1 for d in done), done  # before the first case finished
    assert all(b >= a for a, b in zip(done[:-1], done[1:], strict=True)), done  # never backwards
    assert done[-1] == len(xs) and {t for _, t in line.seen} == {len(xs)}


def test_a_plain_progress_callback_gets_whole_counts_only(tmp_path):
    """api callers' callbacks keep their (int, int) contract."""
    seen = []
    with LocalPool(2) as pool:
        run_cases(toy_cases([5, 6]), slow_steps, open_store(tmp_path), pool,
                  progress=lambda done, total: seen.append((done, total)))
    assert sorted(seen) == [(1, 2), (2, 2)] and all(isinstance(d, int) for d, _ in seen)


FIXTURE_ENV = {**os.environ, "PYTHONPATH": str(Path(__file__).parent)}


def start_fixture_run(folder: Path, lines: int) -> tuple[subprocess.Popen, set[int]]:
    """The fixture's slow cases on 2 workers, once its store holds `lines` lines; with every process below it."""
    proc = subprocess.Popen([sys.executable, str(FIXTURE), str(folder), "2"], env=FIXTURE_ENV)
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end and (not (folder / "cases.csv").exists()
                                          or len((folder / "cases.csv").read_text().splitlines()) < lines):
            time.sleep(0.05)
        below = descendants(proc.pid)
        assert len(below) >= 4, below  # the fork server, the resource tracker and the two workers it forked
    except BaseException:
        proc.kill()
        raise
    return proc, below


def test_sigterm_stops_every_worker_keeps_rows_and_resume_finishes(tmp_path):
    proc, workers = start_fixture_run(tmp_path, 3)
    try:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 130
    finally:
        proc.kill()
    assert wait_gone(workers) == set()
    assert state(tmp_path)["status"] == INCOMPLETE
    stored = (tmp_path / "cases.csv").read_text().splitlines()
    assert 3 <= len(stored) < 9 and all(line.endswith(tuple("0123456789")) for line in stored[1:])
    # every worker was forked from the fork server after it ran the pool's warm-up (fixtures: mark_warm)
    assert all(line.endswith(",1.0") for line in stored[1:]), stored
    rerun = subprocess.run([sys.executable, str(FIXTURE), str(tmp_path), "1"], env=FIXTURE_ENV, timeout=60)
    assert rerun.returncode == 0 and state(tmp_path)["status"] == COMPLETE
    assert state(tmp_path)["resumed"] == len(stored) - 1 and state(tmp_path)["ok"] == 8


def test_a_killed_parent_takes_every_worker_and_the_fork_server_with_it(tmp_path):
    """kill -9 of the parent runs no cleanup: the fork server sees its keep-alive pipe close and stops, and each
    worker dies with the server (PR_SET_PDEATHSIG); a worker holding that pipe open would have kept both alive."""
    proc, below = start_fixture_run(tmp_path, 2)
    try:
        proc.kill()
        proc.wait(timeout=10)
    finally:
        proc.kill()
    assert wait_gone(below) == set()


def physics_cases() -> list[Case]:
    sc = api.load("single_span", {"solver.time_step_s": 2e-4})
    return [Case.from_scenario(sc, {"train.speed_kmh": v}, labels={"speed_kmh": v}) for v in (150.0, 300.0)]


def physics_rows(folder: Path, pool) -> list[dict]:
    store = CaseStore(folder)
    store.open(["speed_kmh"], METRIC_COLUMNS, {"tool": "test"}, resume=False)
    with pool:
        outcome = run_cases(physics_cases(), scenario_metrics, store, pool)
    assert outcome.complete
    return [{k: r[k] for k in ("case_id", "speed_kmh", *METRIC_COLUMNS)} for r in outcome.rows]


def test_results_identical_inline_on_a_local_pool_and_on_dask(tmp_path):
    distributed = pytest.importorskip("distributed")
    inline = physics_rows(tmp_path / "inline", InlinePool())
    assert physics_rows(tmp_path / "local", LocalPool(2)) == inline
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  worker_dashboard_address=None) as cluster:
        assert physics_rows(tmp_path / "dask", open_pool(scheduler=cluster.scheduler_address)) == inline
    assert inline[1]["dynamic_factor"] > inline[0]["dynamic_factor"] > 0


def test_runner_layer_imports_no_ros():
    src = Path(__file__).resolve().parents[1] / "trainbridge_ros" / "runner"
    for f in src.glob("*.py"):
        assert "rclpy" not in f.read_text(), f
    code = "import sys, trainbridge_ros.runner; assert 'rclpy' not in sys.modules and 'distributed' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_a_worker_that_cannot_be_started_is_a_broken_pool_the_runner_replaces(tmp_path, monkeypatch):
    """Once in CI, submit raised OSError (EBADF) out of run_cases: a worker forked while the executor tore down
    after another died was sent pipes being closed. Workers are now all forked at the first submit; a start that
    still fails is a broken pool, replaced like one whose worker died, and every case is run."""
    import errno

    with LocalPool(2) as pool:
        real, calls = ProcessPoolExecutor.submit, []

        def fails_once(self, fn, *args):  # noqa: ANN001, ANN202
            calls.append(1)
            if len(calls) == 2:
                raise OSError(errno.EBADF, os.strerror(errno.EBADF))
            return real(self, fn, *args)

        monkeypatch.setattr(ProcessPoolExecutor, "submit", fails_once)
        progress = NotedProgress()
        outcome = run_cases(toy_cases([5, 6, 7]), square, open_store(tmp_path), pool, progress=progress)
        assert len(pool._executor._processes) == 2  # noqa: SLF001 - both forked at once by the replacement pool
    assert outcome.complete and sorted(r["y"] for r in outcome.rows) == [25.0, 36.0, 49.0]
    assert progress.notes and "a worker process died" in progress.notes[0]


def test_api_sweep_runs_in_the_balanced_order_and_returns_the_speeds_order(tmp_path, monkeypatch):
    """api.sweep takes the sweep command's order (runner/order.speed_order: slowest passes first, then swaps), and
    its rows still follow the speeds as given."""
    submitted = []
    real_submit = LocalPool.submit

    def noted(self, fn, case):  # noqa: ANN001, ANN202
        submitted.append(case.labels["speed_kmh"])
        return real_submit(self, fn, case)

    monkeypatch.setattr(LocalPool, "submit", noted)
    speeds = [300.0, 80.0, 200.0, 120.0, 250.0]
    rows = api.sweep(api.load("single_span", {"solver.time_step_s": 2e-4}), speeds, workers=2)
    assert [r["speed_kmh"] for r in rows] == speeds
    cases = api.speed_cases(api.load("single_span", {"solver.time_step_s": 2e-4}), speeds)
    assert submitted == [c.labels["speed_kmh"] for c in speed_order(cases, 2)] != speeds
