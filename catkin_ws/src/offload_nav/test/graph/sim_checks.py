#!/usr/bin/env python3
"""rostest checks of the running simulator graph (launched by sim.test in the wall_ahead world)."""
import math
import time
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import LaserScan, Temperature

from offload_nav.core.params import from_mapping
from offload_nav.core.paths import resolve
from offload_nav.msg import Collision
from offload_nav.sim.jackal_sim import JackalSim, SimConfig
from offload_nav.srv import ResetSim, ResetSimRequest
from offload_nav.world import load_world


class SimGraph(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("sim_checks")
        cls.cmd = rospy.Publisher("cmd_vel", Twist, queue_size=1)
        rospy.wait_for_service("jackal_sim/reset", timeout=30)
        cls.reset_srv = rospy.ServiceProxy("jackal_sim/reset", ResetSim)
        cls.truth = None
        rospy.Subscriber("ground_truth/odom", Odometry, cls._on_truth, queue_size=1)

    @classmethod
    def _on_truth(cls, msg):
        cls.truth = msg

    def setUp(self):
        self.assertTrue(self.reset_srv(ResetSimRequest()).success)

    def drive(self, v, w, seconds):
        end = rospy.Time.now() + rospy.Duration(seconds)
        rate = rospy.Rate(20)
        while rospy.Time.now() < end and not rospy.is_shutdown():
            self.cmd.publish(self.twist(v, w))
            rate.sleep()

    @staticmethod
    def twist(v, w):
        t = Twist()
        t.linear.x, t.angular.z = v, w
        return t

    def test_scans_come_at_the_scan_rate_of_sim_time(self):
        stamps = []
        sub = rospy.Subscriber("scan", LaserScan, lambda m: stamps.append(m.header.stamp.to_sec()), queue_size=50)
        deadline = time.monotonic() + 30.0
        while len(stamps) < 21 and time.monotonic() < deadline:
            time.sleep(0.05)
        sub.unregister()
        self.assertGreaterEqual(len(stamps), 21, "fewer than 21 scans in 30 s")
        gaps = np.diff(stamps[:21])
        # 10 Hz (jackal_sim's scan_rate) of sim time, each scan stamped one period after the last
        self.assertAlmostEqual(float(np.median(gaps)), 0.1, delta=1e-3, msg=str(gaps))
        self.assertTrue(np.all(gaps > 0), gaps)

    def test_odom_and_tf_present(self):
        odom = rospy.wait_for_message("odom", Odometry, timeout=10)
        self.assertEqual(odom.header.frame_id, "odom")
        self.assertEqual(odom.child_frame_id, "base_link")
        buf = tf2_ros.Buffer()
        tf2_ros.TransformListener(buf)
        buf.lookup_transform("odom", "base_link", rospy.Time(0), rospy.Duration(10))
        laser = buf.lookup_transform("base_link", "laser", rospy.Time(0), rospy.Duration(10))
        self.assertAlmostEqual(laser.transform.translation.z, 0.28, places=3)
        scan = rospy.wait_for_message("scan", LaserScan, timeout=10)
        self.assertEqual(scan.header.frame_id, "laser")
        self.assertEqual(len(scan.ranges), 720)

    def test_temperature_at_the_robot(self):
        msg = rospy.wait_for_message("temperature", Temperature, timeout=10)
        self.assertEqual(msg.header.frame_id, "base_link")
        self.assertAlmostEqual(msg.temperature, rospy.get_param("test_expected_temperature"), places=6)

    def test_clipped_scans_never_exceed_their_limit(self):
        got = {"scan_local": [], "scan_cloud": []}
        subs = [rospy.Subscriber(t, LaserScan, lambda m, t=t: got[t].append(m)) for t in got]
        deadline = rospy.Time.now() + rospy.Duration(3.0)
        while rospy.Time.now() < deadline:
            self.drive(0.3, 0.5, 0.2)
        for s in subs:
            s.unregister()
        for topic, limit in (("scan_local", 1.2), ("scan_cloud", 12.0)):
            self.assertGreater(len(got[topic]), 10, topic)
            for msg in got[topic]:
                self.assertAlmostEqual(msg.range_max, limit, places=5)
                finite = [r for r in msg.ranges if math.isfinite(r)]
                self.assertTrue(all(r < limit for r in finite), f"{topic} has a reading >= {limit}")
        local_inf = sum(math.isinf(r) and r > 0 for r in got["scan_local"][-1].ranges)
        cloud_inf = sum(math.isinf(r) and r > 0 for r in got["scan_cloud"][-1].ranges)
        self.assertGreater(local_inf, cloud_inf)   # the wall 3 m ahead is only in the 12 m scan

    def test_reset_returns_robot_to_start(self):
        self.drive(1.0, 0.8, 1.5)
        rospy.sleep(0.2)
        moved = self.truth.pose.pose.position
        self.assertGreater(math.hypot(moved.x, moved.y), 0.5)
        self.assertTrue(self.reset_srv(ResetSimRequest()).success)
        rospy.sleep(0.3)
        p = self.truth.pose.pose.position
        self.assertLess(math.hypot(p.x, p.y), 0.01)
        odom = rospy.wait_for_message("odom", Odometry, timeout=5)
        self.assertLess(math.hypot(odom.pose.pose.position.x, odom.pose.pose.position.y), 0.01)
        bad = ResetSimRequest(use_pose=True)
        bad.pose.x = 3.0   # inside the wall
        res = self.reset_srv(bad)
        self.assertFalse(res.success)
        self.assertIn("inside an obstacle", res.message)

    def scans_after_reset(self, seed):
        """The node's scans (float32 arrays) in the second after a reset seeded with ``seed``."""
        got = []
        sub = rospy.Subscriber("scan", LaserScan, lambda m: got.append(np.asarray(m.ranges, dtype=np.float32)),
                               queue_size=50)
        rospy.sleep(0.5)
        del got[:]
        self.assertTrue(self.reset_srv(ResetSimRequest(use_seed=True, seed=seed)).success)
        rospy.sleep(1.0)
        sub.unregister()
        return got

    def test_a_seeded_reset_gives_the_in_process_simulators_scans(self):
        """The ROS env seeds each reset as the fast env seeds its episode: the node's first scans after
        it must be those of a JackalSim with the node's ~params reset with the same seed, bit for bit
        (the training env's first 12 m scan then is the graph's)."""
        params = rospy.get_param("jackal_sim")
        sim = JackalSim(load_world(resolve(params["world"], "worlds")),
                        from_mapping(SimConfig, params, "jackal_sim ~params"))
        expected = {}
        for seed in (12345, 12346):
            sim.reset(seed=seed)
            expected[seed] = []
            while len(expected[seed]) < 3:
                res = sim.step()
                if res.scan is not None:
                    expected[seed].append(np.asarray(res.scan, dtype=np.float32))
        self.assertFalse(np.array_equal(expected[12345][0], expected[12346][0], equal_nan=True),
                         "the seed changes nothing: the noise is not seeded")
        for seed in (12345, 12346, 12345):
            got = self.scans_after_reset(seed)
            first = [i for i, g in enumerate(got) if np.array_equal(g, expected[seed][0], equal_nan=True)]
            self.assertTrue(first, f"seed {seed}: none of the {len(got)} scans after the reset is the "
                                   "in-process simulator's first")
            i = first[0]
            self.assertGreaterEqual(len(got), i + 3)
            for k in (1, 2):
                self.assertTrue(np.array_equal(got[i + k], expected[seed][k], equal_nan=True),
                                f"seed {seed}: scan {k + 1} after the reset differs")

    def test_clipper_survives_malformed_scans(self):
        bad_pub = rospy.Publisher("scan", LaserScan, queue_size=10)
        rospy.sleep(1.0)   # let the clippers connect to this second publisher
        for bad in (LaserScan(ranges=[1.0] * 10, angle_min=0.0, angle_max=1.0, angle_increment=0.0,
                              range_min=0.1, range_max=10.0),
                    LaserScan(ranges=[float("nan")] * 5, angle_min=0.0, angle_max=3.0, angle_increment=0.1,
                              range_min=0.1, range_max=10.0),
                    LaserScan(ranges=[], range_max=10.0)):
            bad.header.frame_id = "laser"
            bad_pub.publish(bad)
        bad_pub.unregister()
        # the clippers keep running and keep clipping the simulator's good scans
        for _ in range(3):
            msg = rospy.wait_for_message("scan_local", LaserScan, timeout=5)
            self.assertEqual(len(msg.ranges), 720)
            self.assertAlmostEqual(msg.range_max, 1.2, places=5)

    def test_collision_reported_when_driven_into_wall(self):
        hits = []
        sub = rospy.Subscriber("collision", Collision, hits.append)
        self.drive(1.0, 0.0, 5.0)
        sub.unregister()
        self.assertEqual(len(hits), 1, "one collision when pushing into the wall")
        self.assertEqual(hits[0].count, 1)
        self.assertAlmostEqual(hits[0].position.x, 2.95, delta=0.05)
        x = self.truth.pose.pose.position.x
        self.assertLess(x + 0.254, 2.95 + 1e-3)     # the chassis stays outside the wall


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "sim_graph", SimGraph)
