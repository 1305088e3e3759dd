#!/usr/bin/env python3
"""rostest checks of cloud_link's run-time faults (launched by link_faults.test, wall_ahead world, AP at (0, 0)).

This node drives /clock (sim time = 100 s + wall time), the robot's true position (5 m from the access
point: loss 0.4 %) and the scans, and it is the cloud server cloud_link watches (~cloud_server)."""
import math
import subprocess
import sys
import time
import unittest
from pathlib import Path

import rospy
import rostest
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import LaserScan

from offload_nav.msg import LinkState

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # test/: the helpers in test/support
from support.fake_clock import FakeClockAndRobot  # noqa: E402
from support.reliability_log import record  # noqa: E402


T0 = 100.0
ROBOT = (3.0, 4.0)


class LinkFaults(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("link_faults_checks")
        cls.scan_pub = rospy.Publisher("/scan_cloud", LaserScan, queue_size=50)
        cls.map_pub = rospy.Publisher("/cloud_slam/map", OccupancyGrid, queue_size=1, latch=True)
        cls.states = []
        rospy.Subscriber("/link_state", LinkState, cls.states.append, queue_size=50)
        cls.sim = FakeClockAndRobot(T0, ROBOT)
        cls.odom_pub = cls.sim.odom_pub
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and (cls.scan_pub.get_num_connections() < 1
                                                or cls.odom_pub.get_num_connections() < 1 or not cls.states):
            time.sleep(0.05)
        assert cls.states, "no link_state from cloud_link"
        time.sleep(0.5)

    @classmethod
    def tearDownClass(cls):
        cls.sim.stop()

    @classmethod
    def now(cls):
        return cls.sim.now()


    def scan(self):
        msg = LaserScan()
        msg.header.stamp, msg.header.frame_id = rospy.Time.from_sec(self.now() - 0.05), "laser"
        msg.angle_min, msg.angle_increment = -math.pi, 2 * math.pi / 360
        msg.angle_max = msg.angle_min + 359 * msg.angle_increment
        msg.range_min, msg.range_max = 0.15, 12.0
        msg.ranges = [5.0] * 360
        return msg

    def send_scans(self, n, gap=0.01):
        for _ in range(n):
            self.scan_pub.publish(self.scan())
            time.sleep(gap)
        time.sleep(0.3)

    def set_param(self, name, value):
        rospy.set_param(f"/cloud_link/{name}", value)

    def latest_state(self, after, timeout=5.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            fresh = [s for s in self.states if s.header.stamp.to_sec() > after]
            if fresh:
                return fresh[-1]
            time.sleep(0.02)
        self.fail("no fresh link_state")

    def wait_state(self, pred, timeout, what):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.states and pred(self.states[-1]):
                return self.states[-1]
            time.sleep(0.02)
        self.fail(f"link_state never showed {what} within {timeout} s; last: {self.states[-1] if self.states else None}")

    def test_1_extra_loss_and_forced_down_at_run_time(self):
        got = []
        sub = rospy.Subscriber("/cloud/scan", LaserScan, got.append, queue_size=1000)
        time.sleep(0.5)
        self.send_scans(50)
        self.assertGreaterEqual(len(got), 48, "without faults at most 2 of 50 scans may be lost (p = 0.4 %)")
        # 30 % extra loss, set through the parameter server
        self.set_param("extra_loss", 0.3)
        state = self.wait_state(lambda s: s.loss_probability > 0.29, 5.0, "the extra loss")
        self.assertAlmostEqual(state.loss_probability, 1 - 0.7 * (1 - 0.004), delta=0.01)
        before_drops, before_got = self.latest_state(self.now()).messages_dropped, len(got)
        n = 300
        self.send_scans(n, gap=0.02)
        after_drops = self.latest_state(self.now()).messages_dropped
        delivered, dropped = len(got) - before_got, after_drops - before_drops
        print(f"extra_loss 0.3: {delivered} of {n} scans delivered, messages_dropped +{dropped}", flush=True)
        # (a scan cloud_link's own subscriber queue dropped on a loaded machine is neither)
        self.assertGreaterEqual(delivered + dropped, 0.95 * n, "scans neither delivered nor counted as dropped")
        self.assertLessEqual(delivered + dropped, n)
        self.assertAlmostEqual(dropped / (delivered + dropped), 0.3 + 0.7 * 0.004, delta=0.08)   # ~3 sigma
        # forced down: nothing goes through, link_state says down; then back up
        self.set_param("extra_loss", 0.0)
        self.set_param("force_down", True)
        self.wait_state(lambda s: not s.up and s.capacity_bps == 0.0, 5.0, "the link forced down")
        before = len(got)
        self.send_scans(30)
        self.assertEqual(len(got), before, "scans crossed a link forced down")
        self.set_param("force_down", False)
        self.wait_state(lambda s: s.up and s.loss_probability < 0.01, 5.0, "the link back up")
        before = len(got)
        self.send_scans(30)
        self.assertGreaterEqual(len(got) - before, 28, "scans did not cross again after the link came back")
        sub.unregister()
        record("link_faults_loss_and_down", faults=2, runs=1, crashes=0 if self.alive() else 1, lost=0)

    def test_2_cloud_availability(self):
        # (test 1 unsubscribed: the next scans written find the connection closed)
        self.send_scans(5)
        self.wait_state(lambda s: not s.cloud_available, 5.0, "the cloud unavailable without its server")
        sub = rospy.Subscriber("/cloud/scan", LaserScan, lambda m: None, queue_size=10)
        self.wait_state(lambda s: s.cloud_available, 5.0, "the cloud available once its server subscribes")
        # scans reach the server, which does not answer: unavailable after cloud_timeout (2 s)
        t_sent = self.now()
        for _ in range(40):
            self.send_scans(1, gap=0.1)
            if not self.states[-1].cloud_available:
                break
        self.assertFalse(self.states[-1].cloud_available, "a cloud that never answers stays available")
        waited = self.now() - t_sent
        self.assertGreater(waited, 1.8, f"declared unresponsive after {waited:.1f} s (< cloud_timeout 2 s)")
        # a map from the server: available again
        grid = OccupancyGrid()
        grid.header.frame_id, grid.header.stamp = "map", rospy.Time.from_sec(self.now())
        grid.info.width = grid.info.height = 10
        grid.info.resolution = 0.05
        grid.data = [-1] * 100
        self.map_pub.publish(grid)
        self.wait_state(lambda s: s.cloud_available, 5.0, "the cloud available again after it answered")
        # silent again: unavailable, then retried after cloud_retry (3 s) while no scans are sent
        for _ in range(40):
            self.send_scans(1, gap=0.1)
            if not self.states[-1].cloud_available:
                break
        self.assertFalse(self.states[-1].cloud_available)
        t_down = self.now()
        self.wait_state(lambda s: s.cloud_available, 6.0, "the unresponsive cloud retried after cloud_retry")
        self.assertGreater(self.now() - t_down, 2.5, "retried before cloud_retry")
        # the server goes away
        sub.unregister()
        self.send_scans(5)
        self.wait_state(lambda s: not s.cloud_available, 5.0, "the cloud unavailable after its server left")
        record("link_faults_cloud_availability", faults=3, runs=1, crashes=0 if self.alive() else 1, lost=0)

    @staticmethod
    def alive():
        out = subprocess.run(["rosnode", "ping", "-c", "1", "/cloud_link"], capture_output=True, text=True)
        return "reply from" in out.stdout


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "link_faults", LinkFaults)
