"""Import, bag reading, replay and compare of measured strain, including the error cases."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from graph_helpers import ros_env
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from trainbridge_ros.measured.bags import read_strain, write_strain_bag
from trainbridge_ros.measured.compare import estimate_speed
from trainbridge_ros.measured.delimited import read_delimited
from trainbridge_ros.measured.recording import MeasuredDataError, Recording
from trainbridge_ros.tools import compare as compare_tool
from trainbridge_ros.tools import import_strain

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
CSV = EXAMPLES / "SYNTHETIC_two_span_150kmh_3cars.csv"
META = EXAMPLES / "SYNTHETIC_two_span_150kmh_3cars.yaml"
TS = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope="module")
def example_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("imp") / "synthetic"
    assert import_strain.main([str(CSV), "--meta", str(META), "--out", str(out)]) == 0
    return out


def test_import_round_trip(example_bag):
    rec = read_strain(example_bag)
    src = read_delimited(CSV, unit="microstrain")
    assert rec.names == ["near_pier_span1", "near_pier_span2"]
    assert rec.positions_m == [2.785, 3.785] and rec.z_m == [0.25, 0.25]
    assert np.allclose(rec.t, src.t, atol=1e-9) and np.array_equal(rec.strain, src.strain)
    assert rec.rate_hz == pytest.approx(500.0)
    assert np.abs(rec.strain).max() == pytest.approx(1e-6 * np.abs(np.loadtxt(CSV, delimiter=",", comments="#",
                                                                             skiprows=4)[:, 1:]).max())


@pytest.mark.parametrize("text,line,fragment", [
    ("# only a comment\ntime,a\n", None, "no numeric rows"),
    ("time,a,b\n0.0,1,2\n0.1,1\n", 3, "2 fields where the first data row (line 2) has 3"),
    ("t,a\n0.0,1\n0.2,1\n0.1,1\n", 4, "does not increase"),
    ("t,a\n0.0,1\n0.1,x\n", 3, "non-numeric"),
])
def test_malformed_input_names_file_and_line(tmp_path, text, line, fragment):
    p = tmp_path / "daq.csv"
    p.write_text(text)
    with pytest.raises(MeasuredDataError) as exc:
        read_delimited(p)
    msg = str(exc.value)
    assert fragment in msg and msg.startswith(f"{p}:{line}" if line else f"{p}:")


def test_import_cli_refuses_bad_input_and_leaves_nothing(tmp_path, capsys):
    p = tmp_path / "daq.csv"
    p.write_text("t,a\n0.0,1\n0.0,2\n")
    out = tmp_path / "out" / "bag"
    assert import_strain.main([str(p), "--out", str(out)]) == 2
    assert "does not increase" in capsys.readouterr().err
    assert not out.exists()
    assert import_strain.main([str(CSV), "--out", str(out), "--unit", "strain", "--channels", "a,b,c"]) == 2
    assert not out.exists() and not list((tmp_path / "out").glob(".import-*"))
    with pytest.raises(SystemExit):
        import_strain.main([str(CSV), "--out", str(out), "--unit", "kilostrain"])


def test_no_time_column_with_rate(tmp_path):
    p = tmp_path / "daq.txt"
    p.write_text("% DAQ export\n1.0 2.0\n3.0 4.0\n5.0 6.0\n")
    rec = read_delimited(p, unit="strain", time_column=None, rate_hz=100.0)
    assert np.allclose(rec.t, [0.0, 0.01, 0.02]) and rec.names == ["ch1", "ch2"]


def _bag(path: Path, topic: str, msgtype: str, msgs: list, storage=StoragePlugin.SQLITE3, version=8) -> Path:
    w = Writer(path, version=version, storage_plugin=storage)
    w.open()
    c = w.add_connection(topic, msgtype, typestore=TS)
    for k, m in enumerate(msgs):
        w.write(c, 1_000_000 * (k + 1), TS.serialize_cdr(m, msgtype))
    w.close()
    return path


def test_reads_other_message_types_and_storages(tmp_path):
    T = TS.types
    f64 = [T["std_msgs/msg/Float64"](data=1e-6 * k) for k in range(5)]
    rec = read_strain(_bag(tmp_path / "f64", "/gauge", "std_msgs/msg/Float64", f64))
    assert np.allclose(rec.strain[:, 0], 1e-6 * np.arange(5)) and np.allclose(rec.t, 1e-3 * np.arange(5))
    layout = T["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
    arr = [T["std_msgs/msg/Float32MultiArray"](layout=layout, data=np.array([k, 2 * k], dtype=np.float32))
           for k in range(3)]
    rec = read_strain(_bag(tmp_path / "arr", "/daq", "std_msgs/msg/Float32MultiArray", arr,
                           StoragePlugin.MCAP, 9))
    assert rec.strain.shape == (3, 2) and rec.strain[2, 1] == 4.0
    hdr = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=5, nanosec=0), frame_id="")
    js = [T["sensor_msgs/msg/JointState"](header=hdr, name=["g1"], position=np.zeros(1), velocity=np.zeros(0),
                                          effort=np.array([7e-6])) for _ in range(2)]
    rec = read_strain(_bag(tmp_path / "js", "/s", "sensor_msgs/msg/JointState", js), field="effort")
    assert rec.names == ["g1"] and rec.strain[0, 0] == 7e-6
    pf = T["sensor_msgs/msg/PointField"]
    pts = np.array([(0.0, 1e-6), (1.0, 2e-6)], dtype=[("x", "<f4"), ("eps", "<f8")])
    cloud = T["sensor_msgs/msg/PointCloud2"](
        header=hdr, height=1, width=2, fields=[pf(name="x", offset=0, datatype=7, count=1),
                                               pf(name="eps", offset=4, datatype=8, count=1)],
        is_bigendian=False, point_step=12, row_step=24, data=np.frombuffer(pts.tobytes(), dtype=np.uint8),
        is_dense=True)
    rec = read_strain(_bag(tmp_path / "pc", "/cloud", "sensor_msgs/msg/PointCloud2", [cloud]), field="eps")
    assert np.allclose(rec.strain[0], [1e-6, 2e-6])
    with pytest.raises(MeasuredDataError, match="no field 'nope'"):
        read_strain(tmp_path / "pc", field="nope")


def test_bag_errors(tmp_path, example_bag):
    with pytest.raises(MeasuredDataError, match="no such bag"):
        read_strain(tmp_path / "missing")
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "metadata.yaml").write_text("not: a bag\n")
    with pytest.raises(MeasuredDataError, match="not a readable rosbag2 bag"):
        read_strain(tmp_path / "junk")
    with pytest.raises(MeasuredDataError, match="no topic /nope; the bag has /bridge/strain_measured"):
        read_strain(example_bag, "/nope")
    empty = _bag(tmp_path / "empty", "/gauge", "std_msgs/msg/Float64", [])
    with pytest.raises(MeasuredDataError, match="has no messages"):
        read_strain(empty)
    with pytest.raises(MeasuredDataError, match="already exists"):
        write_strain_bag(Recording(np.zeros(1), np.zeros((1, 1)), ["a"]), example_bag, "/x")


def test_speed_estimate_from_bogie_pattern():
    v = 150 / 3.6
    bogies = np.array([0.0, 16.8, 24.71, 41.51, 49.42, 66.22])  # three cars
    est = estimate_speed(1.0 + bogies / v, 16.8, 24.71)
    assert est["speed_kmh"] == pytest.approx(150.0, rel=1e-9) and est["cars_inferred"] == 3


def test_compare_end_to_end(tmp_path, example_bag):
    out = tmp_path / "cmp"
    code = compare_tool.main(["--measured", str(example_bag), "--channel", "near_pier_span1", "--scenario",
                              "two_span", "--set", "train.speed_kmh=150", "--set", "train.n_cars=3",
                              "--set", "track.approach_length_m=90.0", "--set", "track.exit_length_m=90.0",
                              "--out", str(out)])
    assert code == 0
    r = json.loads((out / "compare.json").read_text())
    assert r["correlation"] > 0.99 and r["peaks_measured"] == r["peaks_simulated"] == 6
    assert r["peak_ratio_sim_over_measured"] == pytest.approx(1.0, abs=0.06)
    assert 1e-6 < r["rms_difference"] < 5e-6  # the synthetic noise (1.5) and offset (3) microstrain, filtered
    assert r["speed_estimate"]["speed_kmh"] == pytest.approx(150.0, rel=0.02)
    assert r["offset_s"] == pytest.approx(0.5, abs=0.01)  # the recording's lead-in
    assert (out / "compare.png").stat().st_size > 10000
    assert compare_tool.main(["--measured", str(tmp_path / "none"), "--scenario", "two_span",
                              "--out", str(out)]) == 2


def test_replay_node_sim_pace_releases_samples_with_the_clock(tmp_path, example_bag):
    """replay_node under a /clock we publish: every sample comes out, stamped on the sim time axis."""
    code = f"""
import sys, time, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from builtin_interfaces.msg import Time
rclpy.init()
n = rclpy.create_node('probe')
qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
got = []
n.create_subscription(JointState, '/bridge/strain_measured', lambda m: got.append(m), qos)
pub = n.create_publisher(Clock, '/clock', qos)
proc = __import__('subprocess').Popen([sys.executable, '-m', 'trainbridge_ros.nodes.replay_node', '--ros-args',
    '-p', 'bag:={example_bag}', '-p', 'time_offset_s:=1.0'])
deadline = time.monotonic() + 60
t = 0.0
while time.monotonic() < deadline and len(got) < 1335:
    pub.publish(Clock(clock=Time(sec=int(t), nanosec=int((t % 1) * 1e9))))
    t += 0.05
    for _ in range(200):  # drain what arrived
        rclpy.spin_once(n, timeout_sec=0.002)
first = got[0].header.stamp.sec + got[0].header.stamp.nanosec * 1e-9 if got else -1
print(len(got), first, list(got[0].name) if got else [])
proc.wait(timeout=30)
print('rc', proc.returncode)
"""
    r = subprocess.run([sys.executable, "-c", code], env=ros_env(), capture_output=True, text=True, timeout=120)
    lines = r.stdout.strip().splitlines()
    assert lines and lines[0].startswith("1335 1.0 ['near_pier_span1', 'near_pier_span2']"), r.stdout + r.stderr
    assert lines[-1] == "rc 0"


def test_replay_node_refuses_a_bad_bag(tmp_path):
    r = subprocess.run([sys.executable, "-m", "trainbridge_ros.nodes.replay_node", "--ros-args", "-p",
                        f"bag:={tmp_path / 'missing'}"], env=ros_env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "no such bag" in r.stderr
