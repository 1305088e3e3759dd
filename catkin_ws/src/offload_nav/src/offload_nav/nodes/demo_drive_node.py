"""Drives the simulated robot with the reactive wander script on the robot's 1.2 m scan for a while,
then prints what the simulator and clippers published (counts, rates, frames, final pose)."""
from __future__ import annotations

import math
import time

import rospy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from tf2_msgs.msg import TFMessage

from offload_nav.core.scan import front_clearance
from offload_nav.msg import Collision
from offload_nav.nav.wander import wander_command
from offload_nav.ros import convert

WATCHED = {"/clock": Clock, "scan": LaserScan, "scan_local": LaserScan, "scan_cloud": LaserScan,
           "odom": Odometry, "ground_truth/odom": Odometry, "/tf": TFMessage, "/tf_static": TFMessage,
           "collision": Collision}


class DemoDrive:
    def __init__(self):
        self.duration = float(rospy.get_param("~duration", 30.0))
        self.counts = {t: 0 for t in WATCHED}
        self.last = {}
        for topic, kind in WATCHED.items():
            rospy.Subscriber(topic, kind, self.on_msg, callback_args=topic, queue_size=50)
        rospy.Subscriber("scan_local", LaserScan, self.on_local_scan, queue_size=1)
        self.cmd = rospy.Publisher("cmd_vel", Twist, queue_size=1)

    def on_msg(self, msg, topic):
        self.counts[topic] += 1
        self.last[topic] = msg

    def on_local_scan(self, msg: LaserScan) -> None:
        angles = [msg.angle_min + i * msg.angle_increment for i in range(len(msg.ranges))]
        v, w = wander_command(front_clearance(convert.scan_ranges(msg), angles))
        t = Twist()
        t.linear.x, t.angular.z = v, w
        self.cmd.publish(t)

    def run(self) -> None:
        while rospy.Time.now().is_zero() and not rospy.is_shutdown():
            time.sleep(0.05)  # no /clock yet: rospy.sleep would wait on sim time
        start = rospy.Time.now()
        rospy.loginfo("demo_drive: wandering for %.0f sim seconds on the 1.2 m scan", self.duration)
        while (rospy.Time.now() - start).to_sec() < self.duration and not rospy.is_shutdown():
            rospy.sleep(0.5)
        self.cmd.publish(Twist())
        self.report((rospy.Time.now() - start).to_sec())

    def report(self, elapsed: float) -> None:
        lines = [f"demo_drive: {elapsed:.1f} sim seconds; published on:"]
        for topic, n in self.counts.items():
            name = rospy.resolve_name(topic)
            lines.append(f"  {name:<28} {n:6d} msgs  {n / elapsed:7.1f} Hz")
        scan = self.last.get("scan")
        if scan is not None:
            lines.append(f"  scan: frame '{scan.header.frame_id}', {len(scan.ranges)} beams, "
                         f"{scan.range_min:.2f}-{scan.range_max:.1f} m")
        for topic in ("scan_local", "scan_cloud"):
            m = self.last.get(topic)
            if m is not None:
                finite = [r for r in m.ranges if math.isfinite(r)]
                lines.append(f"  {topic}: range_max {m.range_max:.1f} m, {len(finite)} returns in the last scan, "
                             f"farthest {max(finite) if finite else float('nan'):.2f} m")
        gt, od = self.last.get("ground_truth/odom"), self.last.get("odom")
        if gt is not None and od is not None:
            p, q = gt.pose.pose.position, od.pose.pose.position
            lines.append(f"  final pose (world): ({p.x:.2f}, {p.y:.2f}); odometry: ({q.x:.2f}, {q.y:.2f}) "
                         f"in the odom frame")
        col = self.last.get("collision")
        lines.append(f"  collisions: {col.count if col else 0}")
        print("\n".join(lines), flush=True)


def main() -> None:
    rospy.init_node("demo_drive")
    DemoDrive().run()
