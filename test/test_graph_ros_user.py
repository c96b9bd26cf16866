"""The graph as a ROS user meets it: params files of every scope, the parameter services `ros2 param dump`
calls, hidden protocol topics, a stock echo subscriber that loses nothing, and the live pace."""

import json
import re

import pytest
from graph_helpers import (
    finish,
    only_bag,
    read_bag,
    run_sim,
    start_fixture,
    start_sim,
    stop,
    summary_of,
    wait_no_processes,
)

SHORT = ("train.n_cars:=1",)
NODES = ("sim_node", "bridge_node", "vehicle_node", "strain_gauge_node", "monitor_node")


def params_file(tmp_path, scope: str, speed: float = 200.0):
    path = tmp_path / f"{scope.strip('/*') or 'all'}.yaml"
    path.write_text(f"{scope}:\n  ros__parameters:\n    train:\n      speed_kmh: {speed}\n")
    return path


@pytest.mark.parametrize("mode", ["one_process", "multi_process"])
def test_params_file_for_every_node_reaches_every_node(tmp_path, mode):
    code, _, err = run_sim(tmp_path / "bags", *SHORT, f"sim.mode:={mode}", params_file=params_file(tmp_path, "/**"))
    assert code == 0, err[-3000:]
    assert summary_of(only_bag(tmp_path / "bags"))["speed_kmh"] == 200.0
    assert wait_no_processes() == []


@pytest.mark.parametrize("mode,scope", [("one_process", "sim_node"), ("multi_process", "sim_node"),
                                        ("one_process", "bridge_node"), ("multi_process", "bridge_node")])
def test_node_scoped_params_file_reaches_every_node_or_stops_with_exit_2(tmp_path, mode, scope):
    code, out, err = run_sim(tmp_path / "bags", *SHORT, f"sim.mode:={mode}", params_file=params_file(tmp_path, scope))
    if mode == "one_process" and scope == "sim_node":  # sim_node hands its scenario to the nodes in its process
        assert code == 0, err[-3000:]
        assert summary_of(only_bag(tmp_path / "bags"))["speed_kmh"] == 200.0
    else:
        assert code == 2, err[-3000:]
        assert re.search(r"train\.speed_kmh: /?sim_node (200|310)\.0, /\w+ (200|310)\.0", err), err[-3000:]
        assert "impact factor" not in out and "Traceback" not in err
    assert wait_no_processes() == []


def report_of(probe) -> dict:
    out, err = stop(probe) if probe.poll() is None else probe.communicate()
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    assert lines, err[-3000:]
    return json.loads(lines[-1])


def test_parameter_services_answer_on_every_node_and_protocol_topics_are_hidden(tmp_path):
    """list/get/describe on every node (the calls of `ros2 param dump` and `ros2 param describe`) during a
    paced run (slow enough that the calls meet a live graph on any machine)."""
    sim = start_sim(tmp_path, *SHORT, "sim.real_time_factor:=0.2", ros_args=("-r", "__ns:=/twin_p"))
    probe = start_fixture("graph_probe.py", "params", "/twin_p", *NODES)
    try:
        probe.wait(timeout=120)
    finally:
        report = report_of(probe)
        code, _, err = finish(sim)
    assert code == 0, err[-3000:]
    for node in NODES:
        p = report["params"][f"/twin_p/{node}"]
        assert p["dumpable"] is True, p
        assert p["count"] == p["got"] == p["described"] > 80, p  # the whole scenario, every value, described
        assert p["ranged"] > 10 and p["speed_kmh"] == 310.0, p
    visible = [t for t in report["topics"] if not any(part.startswith("_") for part in t.split("/"))]
    hidden = sorted(set(report["topics"]) - set(visible))
    assert {"/twin_p/bridge/strain", "/twin_p/bridge/deflection", "/twin_p/monitor/factors", "/clock",
            "/diagnostics"} <= set(visible)
    assert {"/twin_p/_sim/step", "/twin_p/_sim/ack", "/twin_p/_coupling/contact"} <= set(hidden)
    assert wait_no_processes() == []


def test_echo_subscriber_at_real_time_pace_gets_every_message(tmp_path):
    """A live twin next to its sensors runs at real-time pace; a reader with echo's reliability and durability
    gets every sample from its first on. (Its history is the writer's depth, not echo's 5: a starved reader
    process drops samples from a depth-5 history with no lost-message event, seen in suite runs at load 3-4,
    unpaced and paced alike; docs/interfaces.md says so for echo.)"""
    probe = start_fixture("graph_probe.py", "echo", "/twin_e")
    try:
        assert probe.stdout.readline().strip() == "subscribed"
        # 40 km/h: a pass of 4 s of sim time, so that echo matches while it runs
        code, _, err = run_sim(tmp_path, *SHORT, "train.speed_kmh:=40.0", "sim.real_time_factor:=1.0",
                               ros_args=("-r", "__ns:=/twin_e"))
        probe.wait(timeout=60)
    finally:
        report = report_of(probe)
    assert code == 0, err[-3000:]
    assert report["echo_qos_matches"] is True
    assert report["lost"] == 0, report
    # the twin does not wait for outside readers, so echo may match after the first samples (up to half the
    # pass here under load); from then on it gets every sample the bag holds, in order, none missing
    recorded = [ts for ts, _ in read_bag(only_bag(tmp_path))["/twin_e/bridge/strain"]]
    got = report["stamps_ns"]
    assert len(got) >= 10, (len(got), len(recorded))
    assert got == recorded[-len(got):]
    assert wait_no_processes() == []


def test_real_time_factor_paces_the_run_at_wall_clock(tmp_path):
    """A light run (no track, dt = 0.25 ms: 0.45-1.9x real time unpaced on this machine at load averages of
    9-14) paced at a quarter of real time, so that the pace, not the machine, sets the wall time."""
    code, out, err = run_sim(tmp_path, *SHORT, "train.speed_kmh:=100.0", "solver.time_step_s:=0.00025",
                             "track.enabled:=false", "sim.real_time_factor:=0.25")
    assert code == 0, err[-3000:]
    s = summary_of(only_bag(tmp_path))
    assert s["sim_time_s"] > 1.0
    achieved = float(re.search(r"real-time factor ([0-9.]+); bag", out).group(1))  # sim time / wall time
    assert achieved == pytest.approx(0.25, rel=0.10), out
    assert "(requested 0.25)" in err  # the progress log: achieved against requested pace
    assert wait_no_processes() == []


def test_ctrl_c_of_a_paced_run_stops_it(tmp_path):
    import signal
    import time

    proc = start_sim(tmp_path, *SHORT, "sim.real_time_factor:=0.05")
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not any(p.is_dir() for p in tmp_path.iterdir() if tmp_path.exists()):
        time.sleep(0.2)
    time.sleep(3.0)
    proc.send_signal(signal.SIGINT)
    code, _, err = finish(proc, 60)
    assert code == 130, err[-3000:]
    assert "Traceback" not in err
    assert wait_no_processes() == []
