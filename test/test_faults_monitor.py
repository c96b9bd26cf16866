"""The monitor survives any message it is given: fed directly, in this process, without a graph."""

import numpy as np
import pytest
import rclpy
from graph_helpers import read_bag, ros_env
from rclpy.serialization import serialize_message
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import Header

from trainbridge_ros.nodes import topics
from trainbridge_ros.nodes.messages import (
    Coupling,
    DeflectionPeak,
    ProtocolError,
    coupling_msg,
    deflection_peak_msg,
    deflection_peak_of,
)

TS = get_typestore(Stores.ROS2_JAZZY)
JOINT_STATE = "sensor_msgs/msg/JointState"


def strain_cdr(sec: int, nanosec: int) -> bytes:
    """The bytes a replay_node publisher puts on the wire (rclpy's serialize_message can append stray bytes)."""
    t = TS.types
    stamp = t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
    msg = t[JOINT_STATE](header=t["std_msgs/msg/Header"](stamp=stamp, frame_id=""),
                         name=["gauge"], position=np.array([1e-5]), velocity=np.zeros(0), effort=np.zeros(0))
    return bytes(TS.serialize_cdr(msg, JOINT_STATE))


@pytest.fixture
def monitor(tmp_path, monkeypatch):
    for k, v in ros_env().items():
        monkeypatch.setenv(k, v)
    from trainbridge_ros.nodes.monitor_node import MonitorNode

    rclpy.init(args=["monitor_node", "--ros-args", "-p", f"monitor.bag_dir:={tmp_path}", "-p", "train.n_cars:=1"])
    node = MonitorNode()
    yield node
    node.close()
    node.destroy_node()
    rclpy.try_shutdown()


def test_samples_stamped_before_sim_time_zero_are_counted_not_recorded(monitor):
    monitor.on_raw(topics.STRAIN_MEASURED, strain_cdr(-1, 500_000_000))  # a replay with time_offset_s < 0
    monitor.on_raw(topics.STRAIN_MEASURED, b"\x00\x01")  # not even a header
    monitor.on_raw(topics.STRAIN_MEASURED, strain_cdr(0, 4_000_000))
    assert monitor.failure is None and monitor.bag.skipped == 2
    status = monitor.updater.array(Header()).status
    recording = next(s for s in status if s.name == "monitor_node: recording")
    assert recording.level == b"\x01" and "2 not recorded" in recording.message
    monitor.close()
    assert len(read_bag(monitor.bag_path)["/" + topics.STRAIN_MEASURED]) == 1


def test_wrongly_sized_contact_matrix_stops_the_run_naming_the_topic(monitor):
    bad = coupling_msg(Coupling(7, 0, 4_000_000, np.zeros((40, 3))))
    with pytest.raises(ProtocolError, match="_coupling/contact.*40 x 3"):
        monitor.on_raw(topics.CONTACT, serialize_message(bad))
    assert monitor.bag.count == 0 and monitor.metrics.max_deflection == 0.0


def test_deflection_peak_round_trip():
    names = ["deck_00", "deck_01"]
    peak = deflection_peak_of(deflection_peak_msg(names, DeflectionPeak(8_000_000, np.array([1e-3, 2e-3]))),
                              "bridge/deflection_peak", 2)
    assert peak.ns == 8_000_000 and list(peak.position) == [1e-3, 2e-3]
    with pytest.raises(ProtocolError, match="bridge/deflection_peak.*3 deck deflection points"):
        deflection_peak_of(deflection_peak_msg(names, peak), "bridge/deflection_peak", 3)
