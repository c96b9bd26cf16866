"""Twins side by side on one domain, and stray publishers: never a wrong number with exit 0.

Short runs (one car) so the many graphs stay cheap; summary numbers are compared exactly.
"""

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
SPEEDS = {"twin_a": 250.0, "twin_b": 310.0}
NUMBERS = ("impact_factor", "dynamic_factor", "unloading_rate", "max_deflection_m", "static_deflection_m",
           "max_wheel_load_n", "min_wheel_load_n", "rissb_verdict", "sim_time_s", "speed_kmh")


def numbers(s: dict) -> dict:
    return {k: s[k] for k in NUMBERS}


@pytest.fixture(scope="module")
def solo(tmp_path_factory):
    """Each twin's summary when it runs alone (one process)."""
    out = {}
    for name, speed in SPEEDS.items():
        d = tmp_path_factory.mktemp(f"solo_{name}")
        code, _, err = run_sim(d, *SHORT, f"train.speed_kmh:={speed}")
        assert code == 0, err[-3000:]
        out[name] = numbers(summary_of(only_bag(d)))
    return out


def remaps(name: str, renamed: bool) -> tuple[str, ...]:
    args = ("-r", f"__ns:=/{name}")
    if renamed:  # node names are free: participants are known by role
        args += ("-r", "sim_node:__node:=twin_sim", "-r", "bridge_node:__node:=deck", "-r",
                 "monitor_node:__node:=watch")
    return args


@pytest.mark.parametrize("mode", ["one_process", "multi_process"])
def test_two_namespaced_twins_in_parallel_equal_their_solo_runs(tmp_path, mode, solo):
    procs = {name: start_sim(tmp_path / name, *SHORT, f"train.speed_kmh:={speed}", f"sim.mode:={mode}",
                             ros_args=remaps(name, renamed=name == "twin_b"))
             for name, speed in SPEEDS.items()}
    for name, proc in procs.items():
        code, out, err = finish(proc)
        assert code == 0, err[-3000:]
        s = summary_of(only_bag(tmp_path / name))
        assert numbers(s) == solo[name], name
        msgs = read_bag(only_bag(tmp_path / name))
        assert f"/{name}/bridge/deflection" in msgs  # full names in the bag
        # /diagnostics is global: each bag holds its own monitor's statuses only, named by its namespace
        monitor = "watch" if name == "twin_b" else "monitor_node"
        names = {st.name for _, m in msgs["/diagnostics"] for st in m.status}
        assert names and all(n.startswith(f"{name}/{monitor}: ") for n in names), names
    assert wait_no_processes() == []


@pytest.mark.parametrize("mode", ["one_process", "multi_process"])
def test_a_clock_remapped_into_each_namespace_keeps_each_twins_sim_time_apart(tmp_path, mode, solo):
    """Without the remap both twins publish /clock and each bag records both clocks interleaved; with
    `-r /clock:=/<ns>/clock` (passed on to the children) each bag holds its own clock only, monotonic, ending
    at its own sim time, and the numbers are still the solo ones."""
    procs = {name: start_sim(tmp_path / name, *SHORT, f"train.speed_kmh:={speed}", f"sim.mode:={mode}",
                             ros_args=(*remaps(name, renamed=False), "-r", f"/clock:=/{name}/clock"))
             for name, speed in SPEEDS.items()}
    for name, proc in procs.items():
        code, out, err = finish(proc)
        assert code == 0, err[-3000:]
        bag = only_bag(tmp_path / name)
        s = summary_of(bag)
        assert numbers(s) == solo[name], name
        topics = read_bag(bag)
        assert "/clock" not in topics and not any(t.endswith("/clock") and t != f"/{name}/clock" for t in topics)
        ticks = [m.clock.sec + 1e-9 * m.clock.nanosec for _, m in topics[f"/{name}/clock"]]
        assert len(ticks) > 10 and all(b > a for a, b in zip(ticks[:-1], ticks[1:], strict=True))
        assert ticks[-1] == pytest.approx(s["sim_time_s"], abs=1e-9)
    assert wait_no_processes() == []


def test_two_twins_in_one_namespace_never_exit_0_with_wrong_numbers(tmp_path, solo):
    # paced to about 10 s of wall time each, so the two runs overlap whatever their start-up takes (unpaced, a
    # one-car pass can end before the other twin has started, and then there is no clash to detect)
    procs = {name: start_sim(tmp_path / name, *SHORT, f"train.speed_kmh:={speed}", "sim.real_time_factor:=0.05")
             for name, speed in SPEEDS.items()}
    results = {name: finish(proc) for name, proc in procs.items()}
    for name, (code, _, err) in results.items():
        if code == 0:
            assert numbers(summary_of(only_bag(tmp_path / name))) == solo[name], name
        else:
            assert code == 1, err[-3000:]
            assert "Traceback" not in err
            assert "another twin" in err or "Give each twin its own namespace" in err, err[-3000:]
    assert any(code != 0 for code, _, _ in results.values()), "the clash went unnoticed"  # they overlap
    assert wait_no_processes() == []


@pytest.mark.parametrize("topic,kind,fragment", [
    ("_sim/ack", "foreign_ack", "/_sim/ack has 5 publishers where this twin has 4"),
    ("_sim/ack", "unknown_role", "/_sim/ack: 9 is not a valid Role"),
    ("_coupling/contact", "wrong_shape", "/_coupling/contact: a 40 x 3 matrix"),
    ("_sim/step", "not_a_record", "/_sim/step: a record with fields ['hello']"),
])
def test_stray_publisher_on_a_protocol_topic_is_ignored_or_stops_the_run_naming_it(tmp_path, topic, kind, fragment,
                                                                                   solo):
    stray = start_fixture("stray_publisher.py", topic, kind)
    try:
        assert stray.stdout.readline().strip() == "publishing"
        code, out, err = run_sim(tmp_path, *SHORT)
    finally:
        stop(stray)
    assert "Traceback" not in err
    if code == 0:  # the stray was never met: the result must be the solo run's
        assert numbers(summary_of(only_bag(tmp_path))) == solo["twin_b"]
    else:
        assert code == 1, err[-3000:]
        # the malformed message, or the extra publisher counted at the handshake, whichever sim_node meets first
        assert fragment in err or "publishers where this twin has" in err, err[-3000:]
        # named, unless ROS had not yet learnt the stray's node name (rmw then says _NODE_NAME_UNKNOWN_)
        assert "/stray_publisher" in err or "_NODE_NAME_UNKNOWN_" in err, err[-3000:]
        assert "impact factor" not in out
    assert wait_no_processes() == []
