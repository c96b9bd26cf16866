"""The time history in memory, decimated or streamed to disk: the same rows and the same metrics, bitwise;
a streamed history is readable by numpy alone after every way a run can stop (end, Ctrl-C, an error, a
kill -9, a full disk), and a folder that cannot take it is refused before any work."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_faults_bag import MOUNTS, _unmount, read_only_dir, small_disk  # noqa: F401 - the fixture unmounts

from trainbridge_ros import api
from trainbridge_ros.model import history, solver
from trainbridge_ros.model.errors import ConfigError, HistoryError, SolverError
from trainbridge_ros.model.history import NO_HISTORY, STATE_FILE, load_history, open_history
from trainbridge_ros.model.system import build_system
from trainbridge_ros.tools import sweep

ROWS = ("t", "deck_deflection", "deck_acceleration", "wheel_loads", "rail_deflection", "body_acceleration", "wheel_x")
CONSTANTS = ("deck_x", "static_loads", "static_deck_envelope")
CHUNK = 700  # steps per chunk in these tests: 11 chunks in the paper case's 7628 steps, none a multiple of 3
FIXTURE = Path(__file__).parent / "fixtures" / "history_writer.py"


def stream(path: Path, **extra: object) -> api.Scenario:
    return api.load("single_span", {"solver.history": "stream", "solver.history_path": str(path), **extra})


def state(path: Path) -> dict:
    return json.loads((path / STATE_FILE).read_text())


@pytest.fixture(scope="module")
def in_memory() -> api.RunResult:
    """The paper case with every step kept in memory (the reference every test compares with)."""
    return api.run(api.load("single_span"))


@pytest.fixture(autouse=True)
def small_chunks(monkeypatch):
    monkeypatch.setattr(solver, "CHUNK_STEPS", CHUNK)


def test_streamed_rows_and_metrics_are_bitwise_the_in_memory_ones(tmp_path, in_memory):
    res = api.run(stream(tmp_path / "h"))
    assert isinstance(res.wheel_loads, np.memmap) and not res.wheel_loads.flags.writeable  # read lazily
    assert res.metrics == in_memory.metrics and res.wheel_names == in_memory.wheel_names
    for name in ROWS + CONSTANTS:
        assert np.array_equal(getattr(res, name), getattr(in_memory, name)), name
        assert np.array_equal(np.load(tmp_path / "h" / f"{name}.npy"), getattr(in_memory, name)), name  # numpy alone
    assert [str(s) for s in np.load(tmp_path / "h" / "wheel_names.npy")] == in_memory.wheel_names
    s = state(tmp_path / "h")
    assert s["status"] == "complete" and s["rows_written"] == s["rows_expected"] == len(in_memory.t)
    assert s["metrics"] == in_memory.metrics and s["rows"]["wheel_loads"]["unit"] == "N"
    assert sorted(p.name for p in (tmp_path / "h").iterdir() if p.name.startswith(".")) == []  # no reserve left
    again = load_history(tmp_path / "h")
    assert again.metrics == in_memory.metrics and np.array_equal(again.rail_deflection, in_memory.rail_deflection)


def test_metrics_are_bitwise_the_same_whatever_is_kept(tmp_path, in_memory):
    """Metrics come from every step: decimated, streamed-decimated and no history at all give the same."""
    every3 = api.run(api.load("single_span", {"solver.record_every": 3}))
    streamed3 = api.run(stream(tmp_path / "h", **{"solver.record_every": 3}))
    none = solver.run(build_system(api.load("single_span")), history=NO_HISTORY)
    assert every3.metrics == streamed3.metrics == none.metrics == in_memory.metrics
    assert len(every3.t) == len(streamed3.t) == len(in_memory.t) // 3 and len(none.t) == 0
    assert np.array_equal(streamed3.wheel_loads, in_memory.wheel_loads[2::3])  # steps 3, 6, 9, ...
    assert np.array_equal(every3.deck_deflection, streamed3.deck_deflection)


@pytest.mark.parametrize("stop", [KeyboardInterrupt, RuntimeError])
def test_a_stopped_run_leaves_the_rows_written_loadable_and_marked_incomplete(tmp_path, in_memory, stop):
    def stopper(fraction: float) -> None:
        if fraction > 0.4:
            raise stop("stopped by the test")

    with pytest.raises(stop):
        api.run(stream(tmp_path / "h"), progress=stopper)
    s = state(tmp_path / "h")
    n = s["rows_written"]
    assert s["status"] == "incomplete" and 0.4 * len(in_memory.t) < n < len(in_memory.t) and s["metrics"] is None
    assert ("interrupted" if stop is KeyboardInterrupt else "stopped by the test") in s["error"]
    for name in ROWS:
        assert np.array_equal(np.load(tmp_path / "h" / f"{name}.npy"), getattr(in_memory, name)[:n]), name
    with pytest.raises(HistoryError, match="incomplete.*partial=True"):
        load_history(tmp_path / "h")
    part = load_history(tmp_path / "h", partial=True)
    assert part.metrics == {} and np.array_equal(part.wheel_x, in_memory.wheel_x[:n])
    assert not (tmp_path / "h" / ".reserve").exists()


def test_a_nan_in_a_chunk_stops_the_stream_before_it_is_written(tmp_path):
    system = build_system(stream(tmp_path / "h"))
    recorder = open_history(system, 100)
    with pytest.raises(SolverError, match="wheel_loads holds 1 NaN"), recorder:
        out, row0 = recorder.buffers(100)
        out["t"][:10] = np.arange(1, 11) * system.dt
        out["p"][3, 0] = np.nan
        recorder.commit(10, 10)
    assert state(tmp_path / "h")["status"] == "incomplete" and state(tmp_path / "h")["rows_written"] == 0
    assert np.load(tmp_path / "h" / "wheel_loads.npy").shape == (0, system.vehicle.n_wheels)


def test_a_killed_writer_leaves_files_numpy_refuses_and_rows_the_state_vouches_for(tmp_path, in_memory):
    folder = tmp_path / "h"
    proc = subprocess.Popen([sys.executable, str(FIXTURE), str(folder), "500"], stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if (folder / STATE_FILE).exists() and state(folder)["rows_written"] >= 1500:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read()
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait(30)
    s = state(folder)
    assert s["status"] == "running" and s["rows_written"] < s["rows_expected"]
    with pytest.raises(ValueError, match="not fully written|mmap length"):
        np.load(folder / "wheel_loads.npy")  # never a short file that loads as a whole pass
    part = load_history(folder, partial=True)
    n = s["rows_written"]
    for name in ROWS:
        assert np.array_equal(getattr(part, name), getattr(in_memory, name)[:n]), name
    with pytest.raises(ConfigError, match="solver.history_overwrite"):
        api.run(stream(folder))  # a dead writer's folder is replaced only when asked
    assert api.run(stream(folder, **{"solver.history_overwrite": True})).metrics == in_memory.metrics


def test_a_full_disk_stops_the_sweep_with_exit_1_naming_the_file(tmp_path, monkeypatch, capsys, in_memory):
    disk = small_disk(tmp_path, "4m")  # the pre-check passes (3.3 MB needed); another writer fills it mid-run

    def filler(*_args):
        def fill(percent: int) -> None:
            if percent >= 30 and not (disk / "filler").exists():
                with open(disk / "filler", "wb") as fh:
                    try:
                        while True:
                            fh.write(bytes(64 * 1024))
                    except OSError:
                        pass
        return fill

    monkeypatch.setattr(sweep, "Progress", filler)
    code = sweep.main(["--speeds", "310", "--out", str(disk / "out"), "--set", "solver.history=stream"])
    err = capsys.readouterr().err
    folder = disk / "out" / "time_history"
    assert code == 1 and "No space left on device writing" in err and str(folder) in err and "Traceback" not in err
    s = state(folder)
    assert s["status"] == "incomplete" and "No space left" in s["error"] and 0 < s["rows_written"] < s["rows_expected"]
    for name in ROWS:
        assert np.array_equal(np.load(folder / f"{name}.npy"), getattr(in_memory, name)[:s["rows_written"]]), name
    assert not (folder / ".reserve").exists() and not (disk / "out" / "sweep.csv").exists()


def test_sweep_streams_one_speed_and_a_later_run_replaces_it(tmp_path):
    out = tmp_path / "out"
    assert sweep.main(["--speeds", "310", "--out", str(out), "--set", "solver.history=stream"]) == 0
    assert state(out / "time_history")["status"] == "complete" and not (out / "time_history.npz").exists()
    assert (out / "wheel_load_history.png").stat().st_size > 5000 and (out / "sweep.csv").exists()
    assert sweep.main(["--speeds", "310", "--out", str(out)]) == 0  # in memory now: no stale folder beside the NPZ
    assert (out / "time_history.npz").exists() and not (out / "time_history").exists()


def bad(args: list[str], capsys) -> str:
    assert sweep.main(["--speeds", "310", *args]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


def test_folders_that_cannot_take_the_history_are_refused_before_any_work(tmp_path, capsys):
    out = ["--out", str(tmp_path / "out"), "--set", "solver.history=stream"]
    (tmp_path / "file").write_text("")
    assert "it is a file" in bad([*out, "--set", f"solver.history_path={tmp_path / 'file'}"], capsys)
    ro = read_only_dir(tmp_path)
    assert "read-only" in bad([*out, "--set", f"solver.history_path={ro / 'h'}"], capsys)
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    for overwrite in ("false", "true"):  # never deletes a folder of other files
        err = bad([*out, "--set", f"solver.history_path={tmp_path / 'mine'}", "--set",
                   f"solver.history_overwrite={overwrite}"], capsys)
        assert "notes.txt" in err
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep me"
    assert "record_every = 0: an integer >= 1" in bad([*out, "--set", "solver.record_every=0"], capsys)
    assert "several speeds" in bad(["--speeds", "300,310", *out], capsys)
    with pytest.raises(ConfigError, match="solver.history_path.*required with solver.history = stream"):
        api.load("single_span", {"solver.history": "stream"})
    assert not (tmp_path / "out" / "time_history").exists()


def test_an_existing_history_is_kept_unless_overwrite_is_set(tmp_path, capsys, in_memory):
    folder = tmp_path / "h"
    api.run(stream(folder, **{"solver.record_every": 50}))
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    err = bad(["--out", str(tmp_path / "out"), "--set", "solver.history=stream", "--set",
               f"solver.history_path={folder}"], capsys)
    assert "solver.history_overwrite: true" in err
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
    s = state(folder)
    s.update(status="running", writer_pid=os.getppid())  # a live process (pytest's parent) writing it
    (folder / STATE_FILE).write_text(json.dumps(s))
    with pytest.raises(ConfigError, match=f"process {os.getppid()} is"):
        api.run(stream(folder, **{"solver.history_overwrite": True}))


def test_a_disk_too_small_for_the_history_is_refused_before_any_work(tmp_path, capsys):
    disk = small_disk(tmp_path, "1m")
    err = bad(["--out", str(tmp_path / "out"), "--set", "solver.history=stream", "--set",
               f"solver.history_path={disk / 'h'}"], capsys)
    assert "needs 3.3 MB" in err and "solver.record_every" in err
    assert list(disk.iterdir()) == []


def test_a_memory_history_the_machine_cannot_hold_is_refused_before_any_work(tmp_path, capsys, monkeypatch,
                                                                            in_memory):
    """numpy commits the zeroed rows only as they are written: without the check a pass too long for the
    machine's memory would be killed part-way, after minutes of work."""
    need = sum(getattr(in_memory, name).nbytes for name in ROWS)  # what the kept rows take
    monkeypatch.setattr(history, "available_memory_bytes", lambda: need - 1)
    err = bad(["--out", str(tmp_path / "out")], capsys)
    assert "solver.history = 'memory'" in err and f"needs {need / 1e6:.0f} MB" in err
    assert "solver.record_every >= 2" in err and "solver.history: stream" in err
    assert not [p for p in (tmp_path / "out").rglob("*") if p.is_file()]  # nothing written
    monkeypatch.setattr(history, "available_memory_bytes", lambda: need // 2 + 1)  # what the advice leaves
    res = api.run(api.load("single_span", {"solver.record_every": 2}))
    assert res.metrics == in_memory.metrics


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl_c", "sigterm"])
def test_ctrl_c_or_sigterm_stops_the_sweep_command_with_130_and_the_rows_written_loadable(tmp_path, sig):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "trainbridge_ros.tools.cli", "sweep", "--speeds", "310", "--out", str(out),
           "--set", "solver.history=stream", "--set", "train.n_cars=10"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    folder = out / "time_history"
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if (folder / STATE_FILE).exists() and state(folder)["rows_written"] > 0:
                break
            time.sleep(0.05)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    s = state(folder)
    assert proc.returncode == 130 and "interrupted: the rows written so far are in" in err and "Traceback" not in err
    assert s["status"] == "incomplete" and "interrupted" in s["error"] and 0 < s["rows_written"] < s["rows_expected"]
    assert np.load(folder / "wheel_loads.npy").shape == (s["rows_written"], 40)
    assert not (out / "sweep.csv").exists()


def test_the_memory_bound_on_kept_values_gives_way_to_the_disk_check_when_streaming(tmp_path, monkeypatch):
    from trainbridge_ros.model import limits

    monkeypatch.setattr(limits, "MAX_RECORDED_VALUES", 1000)  # far below the paper case's 312,748 values
    with pytest.raises(ConfigError, match="solver.record_every.*recorded time-history values"):
        api.run(api.load("single_span"))
    disk = small_disk(tmp_path, "1m")
    with pytest.raises(ConfigError, match="solver.history_path.*needs 3.3 MB"):
        api.run(stream(disk / "h"))
