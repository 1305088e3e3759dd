"""What the running graph did, counted from its topics: scans processed on the robot and in the cloud
(and their computation, range_max x beams of each, whatever range the step chose), cloud maps received,
collisions, and the true path length. Shared by :class:`NavigationEnvROS` and the
mission node, which both account an episode from the outside of the graph."""
from __future__ import annotations

import math
import threading
from typing import Optional

import rospy
from nav_msgs.msg import OccupancyGrid, Odometry
from sensor_msgs.msg import LaserScan

from offload_nav.msg import Collision
from offload_nav.offload.costs import scan_computation

TOPICS = {"robot_scans": ("scan_local", LaserScan), "cloud_scans": ("cloud/scan", LaserScan),
          "cloud_maps": ("cloud_map", OccupancyGrid), "collisions": ("collision", Collision)}


class GraphCounters:
    """Message counts per :data:`TOPICS` key since :meth:`start`, and the true position and path length
    from ``ground_truth/odom`` (only messages stamped at or after the start: a reset teleports the robot)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.counts = dict.fromkeys(TOPICS, 0)
        self.computation = 0.0
        self.truth: Optional[tuple[float, float]] = None
        self.path_length = 0.0
        self.since = math.inf
        for key, (topic, kind) in TOPICS.items():
            rospy.Subscriber(topic, kind, self._count, callback_args=key, queue_size=20)
        rospy.Subscriber("ground_truth/odom", Odometry, self._on_truth, queue_size=20)

    def start(self, t0: float) -> None:
        """Zeroes the counts and the path; ground truth stamped before ``t0`` is ignored from now on."""
        with self.lock:
            self.counts = dict.fromkeys(TOPICS, 0)
            self.computation = 0.0
            self.truth, self.path_length, self.since = None, 0.0, t0

    def _count(self, msg, key: str) -> None:
        with self.lock:
            self.counts[key] += 1
            if isinstance(msg, LaserScan) and math.isfinite(msg.range_max):
                self.computation += scan_computation(msg.range_max, len(msg.ranges))

    def _on_truth(self, msg: Odometry) -> None:
        if msg.header.stamp.to_sec() < self.since:
            return
        p = (msg.pose.pose.position.x, msg.pose.pose.position.y)
        with self.lock:
            if self.truth is not None:
                self.path_length += math.hypot(p[0] - self.truth[0], p[1] - self.truth[1])
            self.truth = p

    def snapshot(self) -> dict:
        """The counts, ``scan_computation`` (of the robot and cloud scans), ``truth`` and ``path_length`` now."""
        with self.lock:
            return {**self.counts, "scan_computation": self.computation, "truth": self.truth,
                    "path_length": self.path_length}
