#!/usr/bin/env python3
"""rostest checks of cloud_link alone (launched by link.test in the wall_ahead world, AP at (0, 0)).

This node is the whole rest of the system: it publishes /clock (sim time = 100 s + wall time since
start, in 1 ms steps), the robot's true position and scans, and measures arrival times on its own
clock."""
import io
import math
import statistics
import sys
import time
import unittest
from pathlib import Path

import numpy as np
import rospy
import rostest
from nav_msgs.msg import Odometry
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Bool

from offload_nav.core.paths import resolve
from offload_nav.core.scan_codec import scan_message_bytes
from offload_nav.msg import LinkState
from offload_nav.net.cloud_link import episode_link_rng
from offload_nav.net.link_model import LinkConfig, LinkModel
from offload_nav.ros.grid_convert import cells
from offload_nav.ros.numpy_wire import NumpyLaserScan, NumpyOccupancyGrid
from offload_nav.srv import ResetLink, ResetLinkRequest
from offload_nav.world import load_world

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # test/: the helpers in test/support
from support.fake_clock import FakeClockAndRobot  # noqa: E402
from support.latency_allowance import TRANSPORT_ALLOWANCE  # noqa: E402
from support import perf  # noqa: E402

T0 = 100.0
ROBOT = (3.0, 4.0)       # 5 m from the access point: ~11.8 Mbit/s with the defaults, loss 0.4 %
TOLERANCE = 0.2


def size_of(msg):
    """Bytes on the link: a scan in the link's wire format (as the training env counts it), a map serialized."""
    if isinstance(msg, LaserScan):
        return scan_message_bytes(msg.ranges, msg.range_max)
    buf = io.BytesIO()
    msg.serialize(buf)
    return buf.tell()


class LinkGraph(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("link_checks")
        world = load_world(resolve("test/worlds/wall_ahead.yaml"))
        cls.model = LinkModel(LinkConfig(), world.network)
        cls.scan_pub = rospy.Publisher("/scan_cloud", LaserScan, queue_size=10)
        cls.map_pub = rospy.Publisher("/cloud_slam/map", NumpyOccupancyGrid, queue_size=1, latch=True)
        cls.request_pub = rospy.Publisher("/auto/offload_request", Bool, queue_size=1, latch=True)
        cls.sim = FakeClockAndRobot(T0, ROBOT)
        cls.odom_pub = cls.sim.odom_pub
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and (cls.scan_pub.get_num_connections() < 3
                                                or cls.odom_pub.get_num_connections() < 3
                                                or cls.map_pub.get_num_connections() < 3):
            time.sleep(0.05)
        assert cls.scan_pub.get_num_connections() >= 3, "the three cloud_link nodes did not subscribe"
        # the robot's position has reached the links: link_state reports its distance to the AP
        expected = math.hypot(*ROBOT)
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            state = rospy.wait_for_message("/link_state", LinkState, timeout=10)
            if abs(state.distance - expected) < 1e-6:
                break

    @classmethod
    def tearDownClass(cls):
        cls.sim.stop()

    @classmethod
    def now(cls):
        return cls.sim.now()


    def collect(self, topic, kind):
        """A subscriber recording (arrival, message), returned once it is connected to a publisher."""
        got = []
        sub = rospy.Subscriber(topic, kind, lambda m: got.append((self.now(), m)), queue_size=50)
        deadline = time.monotonic() + 10.0
        while sub.get_num_connections() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        return got, sub

    @staticmethod
    def scan(beams, stamp):
        msg = LaserScan()
        msg.header.stamp = rospy.Time.from_sec(stamp)
        msg.header.frame_id = "laser"
        msg.angle_min, msg.angle_increment = -math.pi, 2 * math.pi / beams
        msg.angle_max = msg.angle_min + (beams - 1) * msg.angle_increment
        msg.range_min, msg.range_max = 0.15, 12.0
        msg.ranges = [5.0] * beams
        return msg

    def expected_latency(self, msg):
        cap = self.model.state_at(*ROBOT).capacity_bps
        return 8.0 * size_of(msg) / cap + self.model.config.base_rtt

    def send_scans(self, beams_list, gap=0.4):
        sent = {}
        for i, beams in enumerate(beams_list):
            t = self.now()
            msg = self.scan(beams, t - 0.05 - 0.001 * i)     # acquired 50 ms ago; unique stamp
            sent[msg.header.stamp] = (t, self.expected_latency(msg), beams)
            self.scan_pub.publish(msg)
            time.sleep(gap)
        time.sleep(0.5)
        return sent

    def assert_model_latency(self, what, latencies, expected):
        """Each message no earlier than the model's latency less TOLERANCE + TRANSPORT_ALLOWANCE (the link's
        sim clock can lag the sender's, hence the allowance below too): a link without its modelled delay
        fails on any host. The median no later than the model's plus as much holds only on an idle host
        (`make perf`): a loaded one delays every message."""
        delta = TOLERANCE * expected + TRANSPORT_ALLOWANCE
        for latency in latencies:
            rospy.loginfo("link_checks: %s: latency %.4f s, model %.4f s", what, latency, expected)
            self.assertGreaterEqual(latency, expected - delta,
                                    f"{what}: latency {latency:.4f} s, model {expected:.4f} s")
        median = statistics.median(latencies)
        self.assertGreaterEqual(median, expected - delta)
        if not perf.enabled():
            return
        self.assertAlmostEqual(median, expected, delta=delta,
                               msg=f"{what}: median latency {median:.4f} s, model {expected:.4f} s "
                                   f"(latencies {[round(x, 4) for x in latencies]})")

    def test_scans_arrive_with_model_latency_only_when_offloading(self):
        # array subscribers: a plain one's own decoding of 20000 floats would be in the arrival times
        on, s1 = self.collect("/cloud/scan", NumpyLaserScan)
        off, s2 = self.collect("/off/cloud/scan", NumpyLaserScan)
        auto, s3 = self.collect("/auto/cloud/scan", NumpyLaserScan)
        sent = self.send_scans([720, 20000] * 5)
        for s in (s1, s2, s3):
            s.unregister()
        self.assertEqual(off, [], "force=off carried scans")
        self.assertEqual(auto, [], "force=auto carried scans before any offload_request")
        self.assertGreaterEqual(len(on), 9, "at most one of ten scans may be lost (p = 0.4 %)")
        latencies = {}
        for received, msg in on:
            self.assertIn(msg.header.stamp, sent, "the header stamp must be left unchanged")
            t_sent, expected, beams = sent[msg.header.stamp]
            self.assertEqual(len(msg.ranges), beams)
            latencies.setdefault((beams, expected), []).append(received - t_sent)
        arrived = {m.header.stamp for _, m in on}
        lost = [i for i, stamp in enumerate(sorted(sent)) if stamp not in arrived]
        rospy.loginfo("link_checks: scans lost (index in sending order): %s", lost)
        self.assertEqual(sorted(beams for beams, _ in latencies), [720, 20000])
        for (beams, expected), values in sorted(latencies.items()):
            self.assert_model_latency(f"{beams}-beam scan", values, expected)

    def test_map_goes_down_with_model_latency(self):
        got, sub = self.collect("/cloud_map", NumpyOccupancyGrid)
        sent = {}
        for i in range(3):
            grid = NumpyOccupancyGrid()
            grid.header.frame_id = "map"
            grid.header.stamp = rospy.Time.from_sec(self.now() - 0.2)
            grid.info.width, grid.info.height, grid.info.resolution = 400, 280, 0.05
            grid.data = cells(np.full(400 * 280, -1 + i, dtype=np.int8))
            sent[grid.header.stamp] = (self.now(), self.expected_latency(grid), -1 + i)
            self.map_pub.publish(grid)
            deadline = time.monotonic() + 5.0
            while len(got) <= i and time.monotonic() < deadline:
                time.sleep(0.005)
            time.sleep(0.1)
        sub.unregister()
        self.assertGreaterEqual(len(got), 2, "at most one of three maps may be lost (p = 0.4 %)")
        expected = {e for _, e, _ in sent.values()}
        self.assertEqual(len(expected), 1)
        for _, msg in got:
            self.assertIn(msg.header.stamp, sent, "the header stamp must be left unchanged")
            self.assertEqual(len(msg.data), 400 * 280)
            self.assertEqual(set(np.unique(msg.data)), {sent[msg.header.stamp][2]})
        # the same transport allowance as the scans': a 112 000-cell map crosses two Python processes
        self.assert_model_latency("112000-cell map", [received - sent[msg.header.stamp][0] for received, msg in got],
                                  expected.pop())

    def test_link_state_and_nan_position(self):
        state = rospy.wait_for_message("/link_state", LinkState, timeout=10)
        self.assertTrue(state.up and state.offloading)
        self.assertAlmostEqual(state.distance, 5.0, places=6)
        self.assertAlmostEqual(state.capacity_bps, self.model.state_at(*ROBOT).capacity_bps, delta=1.0)
        off = rospy.wait_for_message("/off/link_state", LinkState, timeout=10)
        self.assertTrue(off.up)
        self.assertFalse(off.offloading)
        bad = Odometry()
        bad.pose.pose.position.x = float("nan")
        for _ in range(5):
            self.odom_pub.publish(bad)
        time.sleep(0.5)
        state = rospy.wait_for_message("/link_state", LinkState, timeout=10)
        self.assertAlmostEqual(state.distance, 5.0, places=6, msg="a NaN position must keep the previous one")

    def test_zy_a_seeded_reset_draws_the_training_envs_losses(self):
        """With ~extra_loss 0.5, the scans a seeded ~reset lets through are those the training env's link
        of that episode seed lets through (the same generator, one draw a message), and again after a
        second reset with the same seed."""
        rospy.set_param("/cloud_link/extra_loss", 0.5)
        time.sleep(1.5)                       # re-read every fault_poll_period (1 s)
        reset = rospy.ServiceProxy("/cloud_link/reset", ResetLink)
        try:
            patterns = []
            for _ in range(2):
                res = reset(ResetLinkRequest(use_seed=True, seed=7))
                self.assertTrue(res.success and "seed 7" in res.message, res.message)
                time.sleep(0.2)               # scans stamped before the reset are dropped
                got, sub = self.collect("/cloud/scan", NumpyLaserScan)
                sent = self.send_scans([720] * 16, gap=0.1)
                sub.unregister()
                arrived = {m.header.stamp for _, m in got}
                patterns.append([stamp in arrived for stamp in sorted(sent)])
        finally:
            rospy.set_param("/cloud_link/extra_loss", 0.0)
        model = LinkModel(LinkConfig(extra_loss=0.5), load_world(resolve("test/worlds/wall_ahead.yaml")).network,
                          rng=episode_link_rng(7))
        expected = [model.send(size_of(self.scan(720, 0.0)), 0.1 * i, *ROBOT) is not None for i in range(16)]
        self.assertIn(False, expected)
        self.assertIn(True, expected)
        self.assertEqual(patterns[0], expected, "the seeded reset's losses are not the training env's")
        self.assertEqual(patterns[1], expected, "a second reset with the same seed lost other scans")
        time.sleep(1.5)                       # extra_loss back to 0 before the next test

    def test_zz_auto_follows_offload_request(self):
        got, sub = self.collect("/auto/cloud/scan", LaserScan)
        states, ssub = self.collect("/auto/link_state", LinkState)
        self.request_pub.publish(Bool(True))
        deadline = time.monotonic() + 5.0
        while not any(m.offloading for _, m in states) and time.monotonic() < deadline:
            time.sleep(0.01)
        self.assertTrue(any(m.offloading for _, m in states), "link_state did not report offloading")
        self.send_scans([720, 720, 720], gap=0.2)
        self.assertGreaterEqual(len(got), 2)
        self.request_pub.publish(Bool(False))
        time.sleep(0.5)
        n = len(got)
        self.send_scans([720, 720], gap=0.2)
        sub.unregister()
        ssub.unregister()
        self.assertEqual(len(got), n, "scans carried after offload_request went false")


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "link_graph", LinkGraph)
