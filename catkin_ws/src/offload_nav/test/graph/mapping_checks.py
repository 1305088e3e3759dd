#!/usr/bin/env python3
"""rostest checks of SLAM, link and fusion (launched by mapping.test in the corridor world)."""
import sys
import unittest
from pathlib import Path

import numpy as np
import rospy
import rostest
import tf2_ros
from nav_msgs.msg import OccupancyGrid
from nav_msgs.srv import GetMap
from geometry_msgs.msg import Twist
from std_msgs.msg import Bool

from offload_nav.msg import LinkState, MapFeatures
from offload_nav.ros.numpy_wire import NumpyOccupancyGrid

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # test/: the helpers in test/support
from support.latency_allowance import TRANSPORT_ALLOWANCE  # noqa: E402
from support import perf  # noqa: E402


def known(msg):
    return int(np.count_nonzero(np.asarray(msg.data, dtype=np.int8) >= 0))


class MappingGraph(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("mapping_checks")
        cls.offload = rospy.Publisher("offload_request", Bool, queue_size=1, latch=True)
        cls.cloud_side, cls.robot_side, cls.link = {}, [], None
        # as arrays, so neither arrival time includes this process decoding 200 000 cells one by one
        rospy.Subscriber("cloud_slam/map", NumpyOccupancyGrid, cls.on_cloud_side, queue_size=10,
                         buff_size=2 ** 24)
        rospy.Subscriber("cloud_map", NumpyOccupancyGrid, cls.on_robot_side, queue_size=10,
                         buff_size=2 ** 24)
        rospy.Subscriber("link_state", LinkState, cls.on_link, queue_size=10)

    @classmethod
    def on_cloud_side(cls, msg):
        cls.cloud_side[msg.header.stamp.to_nsec()] = (rospy.Time.now().to_sec(), len(msg.data), cls.link)

    @classmethod
    def on_robot_side(cls, msg):
        cls.robot_side.append((rospy.Time.now().to_sec(), msg))

    @classmethod
    def on_link(cls, msg):
        cls.link = msg

    def test_1_robot_map_frame_stamp_and_dynamic_map(self):
        msg = rospy.wait_for_message("robot_slam/map", OccupancyGrid, timeout=30)
        self.assertEqual(msg.header.frame_id, "map")
        self.assertGreater(msg.header.stamp.to_sec(), 0.0)
        self.assertLessEqual(msg.header.stamp, rospy.Time.now())
        self.assertGreater(known(msg), 100)
        rospy.wait_for_service("robot_slam/dynamic_map", timeout=10)
        res = rospy.ServiceProxy("robot_slam/dynamic_map", GetMap)()
        self.assertEqual(res.map.header.frame_id, "map")
        self.assertEqual(len(res.map.data), res.map.info.width * res.map.info.height)
        self.assertGreater(res.map.info.width, 0)

    def test_2_map_to_odom_tf_stays_fresh(self):
        buf = tf2_ros.Buffer()
        tf2_ros.TransformListener(buf)
        buf.lookup_transform("map", "odom", rospy.Time(0), rospy.Duration(10))
        ages = []
        for _ in range(20):
            rospy.sleep(0.1)
            t = buf.lookup_transform("map", "odom", rospy.Time(0))
            ages.append((rospy.Time.now() - t.header.stamp).to_sec())
        self.assertLess(max(ages), 0.2, f"map->odom went stale: ages {ages}")

    def drive(self, vx, wz, seconds):
        pub = rospy.Publisher("cmd_vel", Twist, queue_size=1)
        end = rospy.Time.now() + rospy.Duration(seconds)
        cmd = Twist()
        cmd.linear.x, cmd.angular.z = vx, wz
        while rospy.Time.now() < end:
            pub.publish(cmd)
            rospy.sleep(0.05)
        pub.publish(Twist())

    def test_3_link_down_cloud_map_stops_and_fused_keeps_robot_map(self):
        self.offload.publish(Bool(False))
        rospy.sleep(3.0)
        n = len(self.robot_side)
        # Offloading off while the robot moves on: cloud_slam's first scan (test 4) comes from here.
        self.drive(0.5, 0.25, 4.0)
        rospy.sleep(1.0)
        self.assertEqual(len(self.robot_side), n, "cloud maps kept arriving with offloading off")
        self.assertFalse(self.link.offloading)
        robot = rospy.wait_for_message("robot_slam/map", OccupancyGrid, timeout=10)
        fused = rospy.wait_for_message("map", OccupancyGrid, timeout=10)
        self.assertEqual(fused.header.frame_id, "map")
        self.assertGreaterEqual(known(fused), known(robot) * 0.98)

    def test_4_link_up_cloud_map_arrives_with_modelled_latency(self):
        self.offload.publish(Bool(True))
        deadline = rospy.Time.now() + rospy.Duration(30.0)
        while rospy.Time.now() < deadline and len(self.robot_side) < 4:
            rospy.sleep(0.2)
        self.assertGreaterEqual(len(self.robot_side), 4, "no cloud maps reached the robot")
        rtt = rospy.get_param("cloud_link/base_rtt")
        errors, early = [], []       # relative: |latency - model| past the allowance; model - latency
        for arrival, msg in self.robot_side:
            sent = self.cloud_side.get(msg.header.stamp.to_nsec())
            if sent is None or sent[2] is None or not sent[2].up:
                continue
            t_sent, size, link = sent
            size_bytes = len(msg.data) + 100       # data dominates the serialized size
            expected = 8.0 * size_bytes / link.capacity_bps + rtt
            late = abs((arrival - t_sent) - expected)
            errors.append(max(0.0, late - TRANSPORT_ALLOWANCE) / expected)
            early.append((expected - (arrival - t_sent) - TRANSPORT_ALLOWANCE) / expected)
        self.assertGreaterEqual(len(errors), 3)
        # no earlier than the model on any host (a link without its delay fails); on time only when idle
        self.assertLess(float(np.median(early)), 0.2, f"maps earlier than the modelled latency: {early}")
        if perf.enabled():
            self.assertLess(float(np.median(errors)), 0.2,
                            f"relative latency errors past {TRANSPORT_ALLOWANCE} s: {errors}")
        fused = rospy.wait_for_message("map", OccupancyGrid, timeout=10)
        robot = rospy.wait_for_message("robot_slam/map", OccupancyGrid, timeout=10)
        self.assertGreater(known(fused), known(robot) * 1.5, "the fused map gained nothing from the cloud")
        feats = rospy.wait_for_message("map_features", MapFeatures, timeout=10)
        self.assertLess(feats.cloud_map_age, 10.0)

    def test_5_cloud_map_started_late_lines_up_with_robot_map(self):
        """cloud_slam got its first scan metres from the start, turned: its map frame must still be the
        robot's (both start at the odom frame), so the robot's walls are walls in the cloud map."""
        robot = rospy.wait_for_message("robot_slam/map", OccupancyGrid, timeout=10)
        cloud = self.robot_side[-1][1]
        def occupied_xy(m):
            d = np.asarray(m.data, dtype=np.int16).reshape(m.info.height, m.info.width)
            rows, cols = np.nonzero(d >= 65)
            r = m.info.resolution
            return (m.info.origin.position.x + (cols + 0.5) * r, m.info.origin.position.y + (rows + 0.5) * r)
        rx, ry = occupied_xy(robot)
        cx, cy = occupied_xy(cloud)
        self.assertGreater(len(rx), 20)
        self.assertGreater(len(cx), 100)
        d2 = (rx[:, None] - cx[None, :]) ** 2 + (ry[:, None] - cy[None, :]) ** 2
        near = np.sqrt(d2.min(axis=1)) <= 2.5 * robot.info.resolution
        self.assertGreater(float(near.mean()), 0.9,
                           f"only {near.mean():.0%} of the robot map's walls are walls in the cloud map")


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "mapping_graph", MappingGraph)
