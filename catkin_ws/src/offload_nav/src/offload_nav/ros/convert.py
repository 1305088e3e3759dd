"""Message <-> numpy conversions at the node boundary."""
from __future__ import annotations

import numpy as np
import rospy
from geometry_msgs.msg import Quaternion, TransformStamped
from sensor_msgs.msg import LaserScan

from offload_nav.core import geometry


def yaw_to_quaternion(yaw: float) -> Quaternion:
    return Quaternion(*geometry.yaw_to_quat(yaw))


def quaternion_to_yaw(q) -> float:
    return geometry.quat_to_yaw(q.x, q.y, q.z, q.w)


def transform(stamp: rospy.Time, parent: str, child: str, x: float, y: float, z: float,
              yaw: float = 0.0, quaternion=None) -> TransformStamped:
    t = TransformStamped()
    t.header.stamp = stamp
    t.header.frame_id = parent
    t.child_frame_id = child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = x, y, z
    t.transform.rotation = quaternion if quaternion is not None else yaw_to_quaternion(yaw)
    return t


def rpy_to_quaternion(roll: float, pitch: float, yaw: float) -> Quaternion:
    return Quaternion(*geometry.rpy_to_quat(roll, pitch, yaw))


def scan_ranges(msg: LaserScan) -> np.ndarray:
    return np.asarray(msg.ranges, dtype=np.float32)


def laser_scan(stamp: rospy.Time, frame: str, ranges: np.ndarray, angle_min: float, angle_increment: float,
               range_min: float, range_max: float, scan_time: float) -> LaserScan:
    msg = LaserScan()
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    msg.angle_min = angle_min
    msg.angle_increment = angle_increment
    msg.angle_max = angle_min + (len(ranges) - 1) * angle_increment
    msg.scan_time = scan_time
    msg.time_increment = scan_time / len(ranges)
    msg.range_min = range_min
    msg.range_max = range_max
    msg.ranges = ranges.tolist()
    return msg


def private_params() -> dict:
    """The node's ``~params`` as a dict (empty when none are set)."""
    params = rospy.get_param("~", {})
    return params if isinstance(params, dict) else {}
