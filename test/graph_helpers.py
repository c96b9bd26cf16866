"""Running sim_node in tests: private ROS domain, localhost discovery, bounded time, nothing left behind."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

TIMEOUT_S = 180


def ros_env() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(100 + os.getpid() % 100)  # private domain per test session
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


def start_sim(bag_dir: Path, *params: str, params_file: Path | None = None) -> subprocess.Popen:
    args = [sys.executable, "-m", "trainbridge_ros.nodes.sim_node", "--ros-args"]
    if params_file:  # first: a later -p wins over it
        args += ["--params-file", str(params_file)]
    args += ["-p", f"monitor.bag_dir:={bag_dir}"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def finish(proc: subprocess.Popen, timeout: float = TIMEOUT_S) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        raise AssertionError(f"sim_node did not finish in {timeout} s:\n{err[-3000:]}") from None
    return proc.returncode, out, err


def run_sim(bag_dir: Path, *params: str, params_file: Path | None = None) -> tuple[int, str, str]:
    return finish(start_sim(bag_dir, *params, params_file=params_file))


def node_processes() -> list[str]:
    """Command lines of any trainbridge node process still alive (should be none after a test)."""
    out = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    return [ln for ln in out.splitlines() if "trainbridge_ros.nodes." in ln and "ps -eo" not in ln]


def wait_no_processes(timeout: float = 15.0) -> list[str]:
    deadline = time.monotonic() + timeout
    while node_processes() and time.monotonic() < deadline:
        time.sleep(0.2)
    return node_processes()


def only_bag(bag_dir: Path) -> Path:
    bags = [p for p in bag_dir.iterdir() if p.is_dir()]
    assert len(bags) == 1, bags
    return bags[0]


def summary_of(bag: Path) -> dict:
    return json.loads((bag.parent / f"{bag.name}_summary.json").read_text())


def read_bag(bag: Path) -> dict[str, list[tuple[int, object]]]:
    """topic -> [(timestamp, deserialized message)] with the Jazzy typestore."""
    out: dict[str, list] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, ts, raw in reader.messages():
            out.setdefault(conn.topic, []).append((ts, reader.deserialize(raw, conn.msgtype)))
    return out


def raw_bag(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, ts, raw in reader.messages():
            out.setdefault(conn.topic, []).append((ts, bytes(raw)))
    return out
