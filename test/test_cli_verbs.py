"""The `trainbridge` command: verbs, help, unknown verbs, the deprecated executable names, entry points."""

from __future__ import annotations

import gc
import importlib
import os
import signal
import subprocess
import sys
import time
from importlib.metadata import entry_points
from pathlib import Path

import pytest
from graph_helpers import ros_env
from measured_helpers import short_export, stop_after_first_block

from trainbridge_ros import entry_points as entry_points_module
from trainbridge_ros.tools import cli
from trainbridge_ros.tools.exit_codes import ExitCode

ROS_EXECUTABLES = ("sim_node", "bridge_node", "vehicle_node", "strain_gauge_node", "monitor_node", "replay_node",
                   "identify_node")


def test_help_lists_every_verb(capsys):
    assert cli.main(["--help"]) == ExitCode.OK
    out = capsys.readouterr().out
    assert all(verb in out for verb in cli.VERBS)
    assert cli.main([]) == ExitCode.BAD_INPUT and "usage: trainbridge VERB" in capsys.readouterr().err


def test_unknown_verb_exits_2_with_a_suggestion(capsys):
    assert cli.main(["swep", "--speeds", "310"]) == ExitCode.BAD_INPUT
    assert "unknown verb 'swep'; did you mean sweep?" in capsys.readouterr().err


@pytest.mark.parametrize("verb", list(cli.VERBS))
def test_every_verb_resolves_and_answers_help(verb, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main([verb, "--help"])
    assert exc.value.code == 0 and "usage:" in capsys.readouterr().out


def test_old_names_still_work_with_a_deprecation_note(capsys, monkeypatch, tmp_path):
    monkeypatch.setattr(sys, "argv", ["sweep", "--speeds", "310", "--out", str(tmp_path / "f"),
                                      "--set", "solver.time_step_s=7"])
    assert cli.sweep() == ExitCode.BAD_INPUT
    err = capsys.readouterr().err
    assert "sweep: deprecated: use `trainbridge sweep`" in err and "solver.time_step_s = 7" in err
    assert set(cli.DEPRECATED_NAMES.values()) <= set(cli.VERBS)


def test_entry_points_one_command_old_names_and_ros_executables():
    scripts = {ep.name: ep.value for ep in entry_points(group="console_scripts")
               if ep.value.startswith("trainbridge_ros.")}
    assert scripts["trainbridge"] == "trainbridge_ros.tools.cli:main"
    for old in cli.DEPRECATED_NAMES:
        assert scripts[old] == f"trainbridge_ros.tools.cli:{old}"
    for name in ROS_EXECUTABLES:  # each imports trainbridge_ros.nodes.<name> with Ctrl-C held, then runs its main
        assert scripts[name] == f"trainbridge_ros.entry_points:{name}"
        assert getattr(entry_points_module, name).__name__ == name
        assert callable(importlib.import_module(f"trainbridge_ros.nodes.{name}").main)


def test_sigterm_during_a_verb_is_an_interrupt_and_leaves_nothing(tmp_path, monkeypatch, capsys):
    """SIGTERM (a job scheduler, `timeout`, systemd) killed a verb outside the runner with exit 143 and left
    import-strain's half-written temporary bag behind; it now stops every verb as Ctrl-C does."""
    p = short_export(tmp_path / "long.csv")
    stop_after_first_block(monkeypatch, lambda: os.kill(os.getpid(), signal.SIGTERM))
    before = signal.getsignal(signal.SIGTERM)
    out = tmp_path / "o" / "bag"
    assert cli.main(["import-strain", str(p), "--out", str(out)]) == ExitCode.INTERRUPTED
    assert "interrupted" in capsys.readouterr().err
    assert not out.exists() and not list((tmp_path / "o").glob(".import-*"))
    assert signal.getsignal(signal.SIGTERM) is before  # the handler is the verb's only


def test_the_console_script_freezes_the_gc_as_its_process_ends(monkeypatch, capsys):
    """main() with no argv is the process's own command: the GC is frozen after the verb, so the teardown skips
    collecting the core's objects (0.5-0.9 s of a sweep's wall time); main(argv) from a caller leaves it alone."""
    monkeypatch.setattr(sys, "argv", ["trainbridge", "--help"])
    gc.unfreeze()
    try:
        assert cli.main(["--help"]) == 0 and gc.get_freeze_count() == 0
        assert cli.main() == 0 and gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()
    assert "verbs:" in capsys.readouterr().out


@pytest.mark.parametrize("delay_s", [0.3, 0.7, 1.1])
def test_ctrl_c_while_a_ros_executable_imports_exits_130_without_a_traceback(tmp_path, delay_s):
    """`ros2 run trainbridge_ros sim_node`, then Ctrl-C at once: the console script's imports (rclpy, numpy,
    scipy: 1-2 s) printed a 40-line KeyboardInterrupt traceback and died of SIGINT (entry_points.py)."""
    script = Path(sys.executable).parent.parent / "lib" / "trainbridge_ros" / "sim_node"
    proc = subprocess.Popen([str(script), "--ros-args", "-p", f"monitor.bag_dir:={tmp_path}"], env=ros_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        time.sleep(delay_s)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == ExitCode.INTERRUPTED and "Traceback" not in err, err


def test_a_full_disk_a_verb_does_not_catch_exits_1_naming_the_file(monkeypatch, capsys):
    """Tried on a 40 kB tmpfs: `trainbridge assess` ended in a traceback out of its assessment.json write."""
    import errno

    def full_disk(args: list[str]) -> int:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "out/assessment.json")

    monkeypatch.setattr(cli, "verb_function", lambda verb: full_disk)
    assert cli.main(["assess", "--max-line-speed-kmh", "120"]) == ExitCode.FAILED
    err = capsys.readouterr().err
    assert "trainbridge assess: error: No space left on device: out/assessment.json" in err and "Traceback" not in err
