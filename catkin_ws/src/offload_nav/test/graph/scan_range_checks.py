#!/usr/bin/env python3
"""rostest checks of the scan range chosen per step (launched by scan_range.test, world wall_ahead: the
wall's face 2.95 m ahead of the start)."""
import bisect
import threading
import time
import unittest

import rospy
import rostest
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float32

from fault_helpers import send_simple_goal
from offload_nav.msg import LinkState, OffloadDecision

ROBOT_RANGE = 1.2
GOAL_X = 2.3          # 0.65 m before the wall: the oracle's range falls below the robot's 1.2 m there
RANGE_LAG = 1.0       # sim s (one decision period): a scan this near a change may carry either range


class ScanRangeGraph(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("scan_range_checks")
        cls.lock = threading.Lock()
        cls.ranges, cls.decisions, cls.local, cls.cloud = [], [], [], []
        rospy.Subscriber("scan_range", Float32, lambda m: cls.keep(cls.ranges, (rospy.Time.now().to_sec(), m.data)))
        rospy.Subscriber("offload_agent/decision", OffloadDecision, lambda m: cls.keep(cls.decisions, m), queue_size=50)
        rospy.Subscriber("scan_local", LaserScan, lambda m: cls.keep(cls.local, m), queue_size=50)
        rospy.Subscriber("cloud/scan", LaserScan, lambda m: cls.keep(cls.cloud, m), queue_size=50)
        # the agent's service comes up at the end of its start (its policy and world loaded), and the cloud
        # is available once cloud_slam answers: a goal sent before either would let the robot drive toward
        # the wall undecided, or with the agent on the robot's scan for want of a cloud (choice 0)
        rospy.wait_for_service("offload_agent/set_operator", timeout=120)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not rospy.is_shutdown():
            try:
                if rospy.wait_for_message("link_state", LinkState, timeout=5.0).cloud_available:
                    break
            except rospy.ROSException:
                pass
        else:
            raise AssertionError("cloud_link never reported the cloud available")
        cls.goal = send_simple_goal(GOAL_X)
        # drive to the goal and a few decisions beyond (sim time)
        deadline = time.monotonic() + 150
        while time.monotonic() < deadline:
            with cls.lock:
                on_board = [d for d in cls.decisions if not d.action]
                if len(cls.decisions) >= 6 and len(on_board) >= 3:
                    break
            time.sleep(0.2)

    @classmethod
    def keep(cls, where, item):
        with cls.lock:
            where.append(item)

    def in_effect(self, t: float) -> float:
        """The scan_range published last before sim time t (inf before the first)."""
        times = [s for s, _ in self.ranges]
        i = bisect.bisect_right(times, t)
        return self.ranges[i - 1][1] if i else float("inf")

    def near(self, t: float, margin: float = RANGE_LAG) -> set:
        """The ranges in effect at some time within ``margin`` of sim time t."""
        times = [s for s, _ in self.ranges]
        lo, hi = bisect.bisect_right(times, t - margin), bisect.bisect_right(times, t + margin)
        return {self.in_effect(t - margin)} | {r for _, r in self.ranges[lo:hi]}

    def test_the_agent_publishes_the_oracles_range(self):
        with self.lock:
            decisions, ranges = list(self.decisions), [r for _, r in self.ranges]
        self.assertGreaterEqual(len(decisions), 6)
        for d in decisions:
            self.assertEqual(d.choice, -1, "oracle-range picks a range of its own")
            self.assertEqual(d.action == 1, d.scan_range > ROBOT_RANGE + 1e-6, d.choice_name)
            self.assertIn(f"{d.scan_range:.3g} m", d.choice_name)
        # the wall is at most 2.83 m ahead (the robot drives toward it from the goal on): the first
        # decision is a cloud scan of at most 3.33 m; near the goal it is on board
        self.assertTrue(ROBOT_RANGE < decisions[0].scan_range <= 2.83 + 0.5 + 0.05, decisions[0].scan_range)
        self.assertEqual(decisions[0].action, 1)
        self.assertTrue(any(d.scan_range < ROBOT_RANGE for d in decisions), [d.scan_range for d in decisions])
        published = {round(r, 4) for r in ranges}
        self.assertTrue({round(d.scan_range, 4) for d in decisions} <= published)

    def test_the_clipped_scans_match_the_range_in_effect(self):
        with self.lock:
            local, cloud = list(self.local), list(self.cloud)
        checked_local = []      # (range_max, the range in effect at its stamp, those within RANGE_LAG)
        for m in local:
            t = m.header.stamp.to_sec()
            if t > self.ranges[0][0] + RANGE_LAG:
                checked_local.append((m.range_max, min(self.in_effect(t), ROBOT_RANGE),
                                      {min(r, ROBOT_RANGE) for r in self.near(t)}))
        # a scan taken as the range changed may carry the range before or after it: the clipper and this
        # test hear of a change at different times, more apart on a loaded host
        near = [any(abs(got - r) < 1e-4 for r in around) for got, _, around in checked_local]
        exact = sum(abs(got - want) < 1e-4 for got, want, _ in checked_local)
        print(f"scan_local: {len(checked_local)} scans, {exact} with the range in effect at their stamp, "
              f"{sum(near)} with one in effect within {RANGE_LAG} s", flush=True)
        self.assertGreaterEqual(sum(near), 0.95 * len(checked_local),
                                [(g, w) for (g, w, _), ok in zip(checked_local, near) if not ok][:40])
        self.assertTrue(any(got < ROBOT_RANGE - 1e-3 for got, _, _ in checked_local), "the robot scan got shorter")
        for m in local:
            finite = [r for r in m.ranges if r == r and abs(r) != float("inf")]
            self.assertTrue(all(r < m.range_max for r in finite), "scan_local holds readings beyond its range_max")
        self.assertTrue(cloud, "cloud_link carried scans")
        published = {round(r, 4) for _, r in self.ranges}
        for m in cloud:
            self.assertIn(round(m.range_max, 4), published, "a cloud scan at a range the agent never chose")
            self.assertGreater(m.range_max, ROBOT_RANGE)
            self.assertLess(m.range_max, 12.0, "clipped below the full 12 m: the wall is near")
            finite = [r for r in m.ranges if r == r and abs(r) != float("inf")]
            self.assertTrue(all(r < m.range_max for r in finite))


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "scan_range_graph", ScanRangeGraph)
