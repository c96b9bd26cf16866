"""Faults of the sweep tried as an operator would: bad and absurd input refused before work, implausible
results refused or warned about, a failing speed isolated, Ctrl-C with every worker stopped, --resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from process_helpers import descendants

from trainbridge_ros import api
from trainbridge_ros.runner.workers import scenario_metrics
from trainbridge_ros.tools import sweep
from trainbridge_ros.tools.exit_codes import ExitCode

FAST = ["--set", "solver.time_step_s=2e-4"]
BARE_FORCE = ["--set", "track.enabled=false", "--set", "train.vehicle=moving_force", "--set", "train.n_cars=1",
              "--set", "train.initial_gap_m=0.0", "--set", "train.run_out_m=0.0"]


def run_main(args: list[str], capsys) -> tuple[int, str]:
    try:
        code = sweep.main(args)
    except SystemExit as exc:  # argparse refuses with exit 2
        code = exc.code
    return int(code), capsys.readouterr().err


def test_out_that_is_a_file_exits_2_before_work(tmp_path, capsys):
    target = tmp_path / "results.txt"
    target.write_text("keep me")
    code, err = run_main(["--speeds", "310", "--out", str(target)], capsys)
    assert code == ExitCode.BAD_INPUT and "exists and is not a folder" in err
    assert target.read_text() == "keep me"


@pytest.mark.parametrize("value", [".inf", "-.inf", ".nan", "1e308"])
def test_non_finite_and_absurd_magnitudes_refused_naming_the_key(tmp_path, capsys, value):
    code, err = run_main(["--speeds", "310", "--out", str(tmp_path / "o"),
                          "--set", f"car.secondary_damping_ns_per_m={value}"], capsys)
    assert code == ExitCode.BAD_INPUT
    assert "car.secondary_damping_ns_per_m" in err and "a finite number" in err
    assert not (tmp_path / "o").exists()


def test_the_api_and_the_nodes_loader_refuse_the_same_values():
    from trainbridge_ros.model.scenario import validate  # what nodes/params.py validates the ROS parameters with

    base = api.load("single_span")
    for value in (float("inf"), float("nan"), 1e308):
        with pytest.raises(api.ConfigError, match="bridge.damping_ratio .*a finite number"):
            api.load("single_span", {"bridge.damping_ratio": value})
        with pytest.raises(api.ConfigError, match="train.speed_kmh"):
            validate({**base.values, "train.speed_kmh": value})


@pytest.mark.parametrize("args, bound", [
    (["--set", "metrics.static_position_step_m=1e-9"], "static reference positions, more than the bound of 200,000"),
    (["--set", "track.segment_length_m=1e-6"], "rail elements, more than the bound of 200,000"),
    (["--set", "irregularity.random=true", "--set", "irregularity.wavelength_min_m=1e-6"],
     "irregularity samples, more than the bound of 2,000,000"),
    (["--speeds", "0.001"], "time steps"),
    (["--speeds", "1:500:0.000001"], "at most 5000 speeds"),
])
def test_counts_from_user_input_are_bounded(tmp_path, capsys, args, bound):
    start = time.monotonic()
    code, err = run_main(["--speeds", "310", "--out", str(tmp_path / "o"), *args], capsys)
    assert code == ExitCode.BAD_INPUT and bound in err
    assert time.monotonic() - start < 10 and not (tmp_path / "o").exists()


def test_deflection_beyond_beam_theory_is_refused_and_a_large_one_warned(tmp_path, capsys):
    code, err = run_main(["--speeds", "100", "--out", str(tmp_path / "a"), *BARE_FORCE,
                          "--set", "moving_force.force_n=1e9"], capsys)
    assert code == ExitCode.FAILED and "beyond L/10, where small-deflection beam theory no longer holds" in err
    code, err = run_main(["--speeds", "100", "--out", str(tmp_path / "b"), *BARE_FORCE,
                          "--set", "moving_force.force_n=1e7"], capsys)
    assert code == ExitCode.OK and "warning: 100 km/h: max deck deflection" in err and "beyond L/100" in err


def flaky_metrics(case):
    """The real worker, except at 300 km/h."""
    if case.labels["speed_kmh"] == 300.0:
        raise api.SolverError("injected failure at 300 km/h")
    return scenario_metrics(case)


def test_a_failing_speed_leaves_no_stale_outputs_and_resume_runs_only_it(tmp_path, capsys, monkeypatch):
    for name in ("sweep.csv", "summary.json", "impact_factor.png"):
        (tmp_path / name).write_text("from an older sweep")
    args = ["--speeds", "280,300,320", "--out", str(tmp_path), "--workers", "1", *FAST]
    monkeypatch.setattr(sweep, "scenario_metrics", flaky_metrics)
    code, err = run_main(args, capsys)
    assert code == ExitCode.FAILED and "300 km/h failed: SolverError: injected failure at 300 km/h" in err
    assert not any((tmp_path / n).exists() for n in ("sweep.csv", "summary.json", "impact_factor.png"))
    assert json.loads((tmp_path / "cases.state.json").read_text())["status"] == "incomplete"
    assert len((tmp_path / "cases.csv").read_text().splitlines()) == 4
    monkeypatch.setattr(sweep, "scenario_metrics", scenario_metrics)
    code, err = run_main(args, capsys)  # neither --resume nor --overwrite: the stored rows are not discarded
    assert code == ExitCode.BAD_INPUT and "holds an unfinished sweep (2 of 3 cases stored)" in err
    assert len((tmp_path / "cases.csv").read_text().splitlines()) == 4
    code, err = run_main([*args, "--resume"], capsys)
    assert code == ExitCode.OK and "2 of 3 speeds taken from" in err
    rows = (tmp_path / "sweep.csv").read_text().splitlines()
    assert [float(r.split(",")[0]) for r in rows[1:]] == [280.0, 300.0, 320.0]
    assert json.loads((tmp_path / "cases.state.json").read_text())["status"] == "complete"
    code, err = run_main([*args[:-2], "--resume"], capsys)  # other time step: another run, refused
    assert code == ExitCode.BAD_INPUT and "cannot resume, it holds a different run" in err
    assert (tmp_path / "sweep.csv").exists()  # and the finished sweep's outputs are left as they were
    code, _ = run_main(["--speeds", "280,320", "--out", str(tmp_path), "--workers", "1", *FAST,
                        "--overwrite"], capsys)
    assert code == ExitCode.OK and len((tmp_path / "cases.csv").read_text().splitlines()) == 3  # afresh


def test_ctrl_c_stops_every_worker_and_marks_the_sweep_incomplete(tmp_path):
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "trainbridge_ros.tools.cli", "sweep", "--speeds", "30:37:1",
           "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        end = time.monotonic() + 90
        while time.monotonic() < end and (not (out / "cases.csv").exists()
                                          or len((out / "cases.csv").read_text().splitlines()) < 2):
            time.sleep(0.1)  # interrupt once a speed is stored and the others are running
        workers = descendants(proc.pid)  # the fork server, the resource tracker and the workers it forked
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole process group
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == ExitCode.INTERRUPTED, err
    assert "interrupted:" in err and "rerun with --resume" in err and "Traceback" not in err
    end = time.monotonic() + 10
    while time.monotonic() < end and any(Path(f"/proc/{p}").exists() for p in workers):
        time.sleep(0.1)
    assert len(workers) >= 4 and not [p for p in workers if Path(f"/proc/{p}").exists()]
    assert json.loads((out / "cases.state.json").read_text())["status"] == "incomplete"
    assert not (out / "sweep.csv").exists()
    stored = (out / "cases.csv").read_text().splitlines()[1:]
    assert 1 <= len(stored) < 8 and all(",ok,," in row for row in stored)
    assert f"interrupted: {len(stored)} of 8 speeds stored" in err


def test_ctrl_c_while_the_fork_server_starts_leaves_no_traceback_and_no_process(tmp_path):
    """The command line starts the pool's fork server before the sweep's imports; a Ctrl-C during the server's
    own imports and warm-up (about 1.3 s) must not print its traceback nor leave it running."""
    cmd = [sys.executable, "-m", "trainbridge_ros.tools.cli", "sweep", "--speeds", "30:37:1",
           "--out", str(tmp_path / "o"), "--workers", "2"]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        end, server = time.monotonic() + 60, set()
        while time.monotonic() < end and not server:
            server = {p for p in descendants(proc.pid) if b"forkserver" in Path(f"/proc/{p}/cmdline").read_bytes()}
            time.sleep(0.02)
        assert server, "no fork server started"
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == ExitCode.INTERRUPTED and "Traceback" not in err, err
    end = time.monotonic() + 10
    while time.monotonic() < end and any(Path(f"/proc/{p}").exists() for p in server):
        time.sleep(0.1)
    assert not [p for p in server if Path(f"/proc/{p}").exists()]


@pytest.mark.parametrize("delay_s", [0.4, 0.6, 0.8, 1.0, 1.2, 1.4])
def test_ctrl_c_at_any_moment_of_the_start_exits_130_with_no_traceback(tmp_path, delay_s):
    """Tried at random moments: a Ctrl-C inside numpy's import exited 1 ("Importing the numpy C-extensions
    failed"), one while a worker started left it a FileNotFoundError traceback (8 of 30 tries), one during the
    fork server's launch was lost under load (held_interrupts.py). These moments span the imports, the fork
    server's start and the first workers' (about 0.1-1.3 s; the first 0.1 s is Python's own start-up)."""
    cmd = [sys.executable, "-m", "trainbridge_ros.tools.cli", "sweep", "--speeds", "30:37:1",
           "--out", str(tmp_path / "o"), "--workers", "2"]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, start_new_session=True)
    started = set()
    try:
        time.sleep(delay_s)
        started = descendants(proc.pid)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == ExitCode.INTERRUPTED, err
    assert "Traceback" not in err and "Error" not in err, err
    end = time.monotonic() + 10
    while time.monotonic() < end and any(Path(f"/proc/{p}").exists() for p in started):
        time.sleep(0.1)
    assert not [p for p in started if Path(f"/proc/{p}").exists()]


def test_unreachable_scheduler_exits_2_before_touching_the_folder(tmp_path, capsys):
    code, err = run_main(["--speeds", "200,300", "--out", str(tmp_path), "--scheduler", "notanaddress"], capsys)
    assert code == ExitCode.BAD_INPUT and "Dask scheduler 'notanaddress' not reachable" in err
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_at_the_figures_leaves_no_half_file_and_resume_writes_them(tmp_path, capsys, monkeypatch):
    """Tried on a 96 kB tmpfs: the figures failed after every speed was stored, and a truncated PNG was left with
    only '[Errno 28] No space left on device'. Now no file is half-written, the error names the file, and the
    same command with --resume writes the outputs from the stored speeds without running one."""
    import errno

    from matplotlib.figure import Figure

    real_savefig = Figure.savefig

    def full_disk(self, fname, *a, **kw):
        fname.write(b"\x89PNG half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    args = ["--speeds", "280,320", "--out", str(tmp_path), "--workers", "1", *FAST]
    monkeypatch.setattr(Figure, "savefig", full_disk)
    code, err = run_main(args, capsys)
    assert code == ExitCode.FAILED and "No space left on device" in err and ".png" in err
    assert "with --resume writes the outputs without running a case" in err
    assert not list(tmp_path.glob("*.png")) and not list(tmp_path.glob(".*.tmp"))
    monkeypatch.setattr(Figure, "savefig", real_savefig)
    code, err = run_main([*args, "--resume"], capsys)
    assert code == ExitCode.OK and "2 of 2 speeds taken from" in err
    figures = list(tmp_path.glob("*.png"))
    assert figures and all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in figures)
