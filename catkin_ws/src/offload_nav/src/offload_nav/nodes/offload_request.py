"""The offloading decision on the graph: ``scan_range`` (std_msgs/Float32, latched), then
``offload_request`` (std_msgs/Bool, latched). Published by the offload agent and by NavigationEnvROS."""
from __future__ import annotations

import rospy
from std_msgs.msg import Bool, Float32

from offload_nav.offload.actions import ScanPlan


class OffloadRequest:
    def __init__(self):
        self.range_pub = rospy.Publisher("scan_range", Float32, queue_size=1, latch=True)
        self.request_pub = rospy.Publisher("offload_request", Bool, queue_size=1, latch=True)

    def publish(self, plan: ScanPlan) -> None:
        """scan_range first, so the robot's clipper and cloud_link clip to it by the time offloading starts."""
        self.range_pub.publish(Float32(plan.scan_range))
        self.request_pub.publish(Bool(plan.offloading))
