"""Faults: bad parameters, a participant that dies, Ctrl-C / SIGTERM. Bags stay readable; no process left."""

import contextlib
import os
import signal
import subprocess
import time

import pytest
from graph_helpers import finish, node_processes, only_bag, read_bag, run_sim, start_sim, wait_no_processes


@pytest.mark.parametrize("param,fragment", [
    ("train.speed_kmh:=900.0", "train.speed_kmh"),
    ("train.sped_kmh:=100.0", "train.sped_kmh"),
    ("solver.time_step_s:=0.001", "solver.time_step_s"),
    ("train.speed_kmh:=300", "write 300.0, not 300"),
])
def test_bad_parameter_stops_at_start(tmp_path, param, fragment):
    code, _, err = run_sim(tmp_path, param)
    assert code == 2, err[-2000:]
    assert fragment in err
    assert not tmp_path.exists() or not any(tmp_path.iterdir())  # nothing written
    assert wait_no_processes() == []


# paced at half real time, the 40 km/h pass takes at least 12 s of wall time: the faults below come about 6 s in,
# mid-run (as fast as possible the graph ran the pass in 4.5 s, and the fault met a closing twin)
LONG_RUN = ("sim.mode:=multi_process", "train.speed_kmh:=40.0", "sim.real_time_factor:=0.5")


def child_pid(proc: subprocess.Popen, name: str) -> int:
    """PID of sim_node's child process running the named node (same session as sim_node)."""
    out = subprocess.run(["ps", "-ww", "-eo", "pid=,sid=,args="], capture_output=True, text=True).stdout
    for ln in out.splitlines():
        pid, sid, args = ln.split(None, 2)
        if int(sid) == proc.pid and f"trainbridge_ros.nodes.{name}" in args:
            return int(pid)
    raise AssertionError(f"no {name} child of sim_node: {node_processes()}")


def _wait_for_progress(proc, bag_dir, seconds=60):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        bags = [p for p in bag_dir.iterdir() if p.is_dir()] if bag_dir.exists() else []
        if bags and proc.poll() is None:
            time.sleep(6.0)  # let the run get under way
            return
        time.sleep(0.2)
    raise AssertionError("run did not start")


def test_participant_that_dies_stops_the_run(tmp_path):
    proc = start_sim(tmp_path, *LONG_RUN)
    _wait_for_progress(proc, tmp_path)
    os.kill(child_pid(proc, "vehicle_node"), signal.SIGKILL)
    code, _, err = finish(proc, 60)
    assert code == 1 and "vehicle_node" in err, err[-2000:]
    msgs = read_bag(only_bag(tmp_path))  # closed and readable, holding the run up to the stop
    assert len(msgs["/bridge/deflection"]) > 0
    assert wait_no_processes() == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_stops_every_node_and_closes_the_bag(tmp_path, sig):
    proc = start_sim(tmp_path, *LONG_RUN)
    _wait_for_progress(proc, tmp_path)
    proc.send_signal(sig)
    code, _, err = finish(proc, 60)
    assert code == 130, err[-2000:]
    assert len(read_bag(only_bag(tmp_path))["/bridge/deflection"]) > 0
    assert wait_no_processes() == []


def test_sigterm_while_the_twin_closes_lets_the_close_finish(tmp_path):
    """A SIGTERM just after the summary (the run done, the children and the bag closing) raised out of the
    children's wait: a traceback and exit 1. The close is not cut now, and the finished run exits 0."""
    proc = start_sim(tmp_path, "sim.mode:=multi_process", "train.speed_kmh:=80.0")
    seen = []
    try:
        for line in proc.stderr:
            seen.append(line)
            if "[sim_node]: single_span at" in line and "impact factor" in line:  # the summary: close begins
                time.sleep(0.3)
                proc.send_signal(signal.SIGTERM)
                break
        code, _, err = finish(proc, 60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert seen and "impact factor" in seen[-1], "".join(seen)[-2000:]
    assert code == 0 and "Traceback" not in err, err[-2000:]
    assert len(read_bag(only_bag(tmp_path))["/bridge/deflection"]) > 0
    assert wait_no_processes() == []


def test_hung_participant_times_out_naming_it(tmp_path):
    proc = start_sim(tmp_path, *LONG_RUN, "sim.participant_timeout_s:=3.0")
    _wait_for_progress(proc, tmp_path)
    pid = child_pid(proc, "strain_gauge_node")
    os.kill(pid, signal.SIGSTOP)
    try:
        code, _, err = finish(proc, 60)
    finally:
        with contextlib.suppress(ProcessLookupError):  # sim_node's clean-up may have killed it already
            os.kill(pid, signal.SIGCONT)
    # the monitor answers for the gauges on the steps they publish: sim_node names both, the monitor which one
    assert code == 1 and "monitor_node, strain_gauge_node did not answer" in err, err[-2000:]
    assert "waiting for strain_gauge_node" in err, err[-2000:]
    assert len(read_bag(only_bag(tmp_path))["/bridge/deflection"]) > 0
    assert wait_no_processes() == []
