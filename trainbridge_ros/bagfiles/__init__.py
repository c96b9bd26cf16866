"""Bags that survive faults: recording, unique folders, repair (no rclpy; used by the nodes and by
`trainbridge repair-bag`)."""

from .cdr import serialize
from .folders import check_bag_dir, new_bag_dir, pid_alive, writer_pid
from .metadata import ROS_DISTRO, TopicInfo
from .ordering import StampOrder
from .repair import BagRepairError, Repaired, repair_bag, repair_left_by
from .writer import COMPRESSIONS, BagWriter

__all__ = ["COMPRESSIONS", "ROS_DISTRO", "BagRepairError", "BagWriter", "Repaired", "StampOrder", "TopicInfo",
           "check_bag_dir", "new_bag_dir", "pid_alive", "repair_bag", "repair_left_by", "serialize", "writer_pid"]
