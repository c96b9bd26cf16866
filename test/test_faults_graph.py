"""Faults of the running graph: kill -9, a pause, Ctrl-C, a full disk, a taken bag name, two identical runs.

Short runs (one car, the single span at 310 km/h: 0.48 s of sim time), on the private domain; each test
checks the exit status, the message, that the bag (and summary) are readable and that no process is left.
"""

import os
import signal
import struct
import subprocess
import time
from pathlib import Path

import pytest
import yaml
from graph_helpers import finish, node_processes, only_bag, read_bag, start_sim, summary_of, wait_no_processes
from test_faults_bag import MOUNTS, _unmount, small_disk  # noqa: F401 - the fixture unmounts what it mounted
from test_graph import PROTOCOL_RECORDS
from test_graph_faults import child_pid

SHORT = ("train.n_cars:=1",)
SLOW = ("train.n_cars:=1", "train.speed_kmh:=60.0")  # 2.4 s of sim time: time to interrupt it


def recorded(bag_dir: Path) -> int:
    """Messages the bag's metadata.yaml reports so far (it is kept current while recording)."""
    bags = [p for p in bag_dir.iterdir() if p.is_dir()] if bag_dir.exists() else []
    try:
        return yaml.safe_load((bags[0] / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["message_count"]
    except (IndexError, OSError, TypeError):
        return 0


def wait_recording(proc: subprocess.Popen, bag_dir: Path, messages: int = 1, seconds: float = 90) -> None:
    """Until the run has flushed some of its bag (so it is under way), while sim_node is alive."""
    deadline = time.monotonic() + seconds
    while recorded(bag_dir) < messages:
        assert proc.poll() is None, finish(proc)[2][-2000:]
        assert time.monotonic() < deadline, "the run did not start recording"
        time.sleep(0.1)


def test_kill_9_of_sim_node_leaves_no_orphans_and_a_readable_bag(tmp_path):
    proc = start_sim(tmp_path, "sim.mode:=multi_process", *SLOW)
    wait_recording(proc, tmp_path)
    os.kill(proc.pid, signal.SIGKILL)
    finish(proc, 30)
    assert wait_no_processes(15) == []  # the parent-death signal stopped every child
    assert len(read_bag(only_bag(tmp_path))["/bridge/deflection"]) > 0  # the monitor closed its bag on SIGTERM
    code, _, err = finish(start_sim(tmp_path / "next", *SHORT))  # nothing is left to answer the next run
    assert code == 0, err[-2000:]
    assert summary_of(only_bag(tmp_path / "next"))["bag"] == str(only_bag(tmp_path / "next"))


def test_killed_monitor_stops_the_run_and_sim_node_repairs_its_bag(tmp_path):
    proc = start_sim(tmp_path, "sim.mode:=multi_process", *SLOW)
    wait_recording(proc, tmp_path)
    os.kill(child_pid(proc, "monitor_node"), signal.SIGKILL)
    code, _, err = finish(proc, 60)
    assert code == 1 and "monitor_node exited" in err and "repaired" in err, err[-2000:]
    bag = only_bag(tmp_path)
    assert len(read_bag(bag)["/bridge/deflection"]) > 0
    assert not (bag / ".recording").exists()
    assert wait_no_processes() == []


def test_hung_monitor_stops_the_run_and_its_bag_stays_readable(tmp_path):
    proc = start_sim(tmp_path, "sim.mode:=multi_process", "sim.participant_timeout_s:=2.0", *SLOW)
    wait_recording(proc, tmp_path)
    os.kill(child_pid(proc, "monitor_node"), signal.SIGSTOP)
    code, _, err = finish(proc, 60)
    assert code == 1 and "monitor_node, strain_gauge_node did not answer" in err, err[-2000:]
    assert "waiting for strain_gauge_node" not in err, err[-2000:]  # the gauges did their part
    assert len(read_bag(only_bag(tmp_path))["/bridge/deflection"]) > 0
    assert wait_no_processes() == []


@pytest.mark.parametrize("mode", ["one_process", "multi_process"])
def test_pause_longer_than_the_timeout_does_not_abort(tmp_path, mode):
    proc = start_sim(tmp_path, f"sim.mode:={mode}", "sim.participant_timeout_s:=2.0", *SLOW)
    wait_recording(proc, tmp_path)
    os.killpg(proc.pid, signal.SIGSTOP)  # Ctrl-Z stops the whole foreground group
    time.sleep(4.0)
    os.killpg(proc.pid, signal.SIGCONT)
    code, out, err = finish(proc, 120)
    assert code == 0 and "impact factor" in out, err[-2000:]
    assert summary_of(only_bag(tmp_path))["complete"] is True
    assert wait_no_processes() == []


def test_ctrl_c_in_one_process_mode_logs_no_fatal_error(tmp_path):
    proc = start_sim(tmp_path, *SLOW)
    wait_recording(proc, tmp_path)
    proc.send_signal(signal.SIGINT)
    code, _, err = finish(proc, 60)
    assert code == 130 and "FATAL" not in err and "Traceback" not in err, err[-2000:]
    assert len(read_bag(only_bag(tmp_path))["/bridge/deflection"]) > 0
    assert wait_no_processes() == []


def test_ctrl_c_of_the_whole_multi_process_group_prints_no_traceback(tmp_path):
    proc = start_sim(tmp_path, "sim.mode:=multi_process", *SLOW)
    wait_recording(proc, tmp_path)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal sends on Ctrl-C: every child gets it too
    code, _, err = finish(proc, 60)
    assert code == 130 and "Traceback" not in err and "FATAL" not in err, err[-2000:]
    assert len(read_bag(only_bag(tmp_path))["/bridge/deflection"]) > 0
    assert wait_no_processes() == []


def test_full_disk_stops_the_run_cleanly(tmp_path):
    disk = small_disk(tmp_path, "2m")
    proc = start_sim(disk, *SLOW)  # about 2.5 MB of bag: the 2 MB disk fills on the way
    code, _, err = finish(proc, 120)
    assert code == 1 and "recording failed" in err and "No space left on device" in err, err[-2000:]
    assert "Traceback" not in err
    bag = only_bag(disk)
    assert len(read_bag(bag)["/bridge/deflection"]) > 0
    s = summary_of(bag)
    assert s["complete"] is False and "No space left" in s["bag_error"]
    assert wait_no_processes() == []


def test_taken_bag_name_gets_a_suffix_and_stays_untouched(tmp_path):
    now = time.time()
    taken = [tmp_path / f"single_span_310kmh_{time.strftime('%Y%m%d-%H%M%S', time.localtime(now + s))}"
             for s in range(60)]
    for d in taken:
        d.mkdir()
        (d / "keep").write_text("older run")
    code, _, err = finish(start_sim(tmp_path, *SHORT))
    assert code == 0, err[-2000:]
    new = [p for p in tmp_path.iterdir() if p.is_dir() and p not in taken]
    assert len(new) == 1 and new[0].name.endswith("_2"), new
    assert all((d / "keep").read_text() == "older run" and len(list(d.iterdir())) == 1 for d in taken)
    assert read_bag(new[0])["/bridge/deflection"]


def test_one_and_multi_process_runs_store_identical_bags(tmp_path):
    """Byte for byte, once the run id (drawn at start, in every protocol record) is masked out."""
    stored = []
    for mode in ("one_process", "multi_process"):
        code, _, err = finish(start_sim(tmp_path / mode, f"sim.mode:={mode}", *SHORT))
        assert code == 0, err[-2000:]
        bag = only_bag(tmp_path / mode)
        run_id = struct.pack("<d", float(summary_of(bag)["run_id"]))
        data = (bag / "data_0.mcap").read_bytes()
        assert data.count(run_id) == sum(len(read_bag(bag)[t]) for t in PROTOCOL_RECORDS)
        stored.append((data.replace(run_id, bytes(8)), (bag / "metadata.yaml").read_bytes()))
    assert stored[0] == stored[1]
    assert node_processes() == []
