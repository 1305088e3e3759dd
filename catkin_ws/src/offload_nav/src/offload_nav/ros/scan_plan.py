"""The offloading decision on the graph, one message a decision: ``scan_plan`` (offload_nav/ScanPlan,
latched), published by the offload agent and by NavigationEnvROS; read by the robot's scan clipper and
by cloud_link (:func:`plan_of`)."""
from __future__ import annotations

import math
from typing import Optional

import rospy

from offload_nav.msg import ScanPlan as ScanPlanMsg
from offload_nav.offload.actions import ScanPlan

TOPIC = "scan_plan"


class ScanPlanPublisher:
    def __init__(self):
        self.pub = rospy.Publisher(TOPIC, ScanPlanMsg, queue_size=1, latch=True)

    def publish(self, plan: ScanPlan) -> None:
        self.pub.publish(plan_msg(plan, rospy.Time.now()))


def plan_msg(plan: ScanPlan, stamp) -> ScanPlanMsg:
    msg = ScanPlanMsg()
    msg.header.stamp = stamp
    msg.robot_range = plan.robot_range
    msg.offload = plan.offloading
    msg.cloud_range = plan.cloud_range if plan.offloading else 0.0
    return msg


def plan_of(msg: ScanPlanMsg, warn_period: float) -> Optional[ScanPlan]:
    """The plan a ``scan_plan`` message carries, or None (with a throttled warning naming the field) when
    its robot range, or its cloud range while offloading, is not a positive range (+inf: unclipped)."""
    def positive(r) -> bool:
        return not math.isnan(r) and r > 0.0
    bad = "robot_range" if not positive(msg.robot_range) else \
        "cloud_range" if msg.offload and not positive(msg.cloud_range) else ""
    if bad:
        rospy.logwarn_throttle(warn_period, "%s: ignored a plan on %s: %s %r is not a positive range (m)"
                               % (rospy.get_name(), rospy.resolve_name(TOPIC), bad, getattr(msg, bad)))
        return None
    return ScanPlan(robot_range=float(msg.robot_range),
                    cloud_range=float(msg.cloud_range) if msg.offload else None)
