"""ROS wrapper of :func:`offload_nav.core.scan.clip_ranges`: republishes a scan limited to ~max_range
(and, with ~follow_scan_range, to the robot range of the offload agent's latest ``scan_plan`` when shorter)."""
from __future__ import annotations

import math

import rospy
from sensor_msgs.msg import LaserScan

from offload_nav.core.params import from_mapping
from offload_nav.core.scan import ClipperConfig, ScanError, check_scan, clip_ranges, sanitize_ranges
from offload_nav.msg import ScanPlan
from offload_nav.ros import convert
from offload_nav.ros.scan_plan import TOPIC as PLAN_TOPIC, plan_of
from offload_nav.ros.startup import run_node


class ScanClipperNode:
    def __init__(self):
        self.config = from_mapping(ClipperConfig, convert.private_params(), f"{rospy.get_name()} ~params")
        self.dropped = 0
        self.scan_range = math.inf
        if self.config.follow_scan_range:
            rospy.Subscriber(PLAN_TOPIC, ScanPlan, self.on_plan, queue_size=1)
        self.pub = rospy.Publisher("scan_out", LaserScan, queue_size=5)
        rospy.Subscriber("scan_in", LaserScan, self.on_scan, queue_size=5)
        rospy.loginfo("%s: clipping %s to %.2f m on %s", rospy.get_name(), rospy.resolve_name("scan_in"),
                      self.config.max_range, rospy.resolve_name("scan_out"))

    def on_plan(self, msg: ScanPlan) -> None:
        plan = plan_of(msg, self.config.warn_period)
        if plan is not None:
            self.scan_range = plan.robot_range

    def on_scan(self, msg: LaserScan) -> None:
        try:
            check_scan(len(msg.ranges), len(msg.intensities), msg.angle_min, msg.angle_max,
                       msg.angle_increment, msg.range_min, msg.range_max)
        except ScanError as exc:
            self.dropped += 1
            rospy.logwarn_throttle(self.config.warn_period, "%s: dropped malformed scan on %s (%s); %d dropped"
                                   % (rospy.get_name(), rospy.resolve_name("scan_in"), exc, self.dropped))
            return
        ranges, negative = sanitize_ranges(msg.ranges)
        if negative:
            rospy.logwarn_throttle(self.config.warn_period, "%s: %d negative ranges made NaN"
                                   % (rospy.get_name(), negative))
        limit = min(self.config.max_range, msg.range_max, self.scan_range)
        msg.ranges = clip_ranges(ranges, limit).tolist()
        msg.range_max = limit
        self.pub.publish(msg)


def main() -> None:
    run_node("scan_clipper", ScanClipperNode)
