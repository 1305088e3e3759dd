#!/usr/bin/env python3
"""rostest checks of the scan range chosen per step (launched by scan_range.test, world wall_ahead: the
wall's face 2.95 m ahead of the start): the agent's scan_plan, and the scans the robot's clipper and
cloud_link pass on, each against the plan in effect."""
import bisect
import sys
import threading
import time
import unittest
from pathlib import Path

import rospy
import rostest
from sensor_msgs.msg import LaserScan

from offload_nav.msg import LinkState, OffloadDecision, ScanPlan

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # test/: the helpers in test/support
from support.fault_helpers import send_simple_goal  # noqa: E402

ROBOT_RANGE = 1.2
GOAL_X = 2.3          # 0.65 m before the wall: the oracle's range falls below the robot's 1.2 m there
RANGE_LAG = 1.0       # sim s (one decision period): a scan this near a change may carry either range


class ScanRangeGraph(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("scan_range_checks")
        cls.lock = threading.Lock()
        cls.plans, cls.decisions, cls.local, cls.cloud = [], [], [], []     # plans: (stamp, ScanPlan)
        rospy.Subscriber("scan_plan", ScanPlan, lambda m: cls.keep(cls.plans, (m.header.stamp.to_sec(), m)),
                         queue_size=50)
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
        # the episode's decisions are those from the goal on: one made before the agent's first 12 m scan
        # arrived rightly asks for the full range (nothing is known ahead)
        cls.t_goal = rospy.Time.now().to_sec()
        # drive to the goal and a few decisions beyond (sim time)
        deadline = time.monotonic() + 150
        while time.monotonic() < deadline:
            decisions = cls.episode_decisions()
            if len(decisions) >= 6 and len([d for d in decisions if not d.action]) >= 3:
                break
            time.sleep(0.2)

    @classmethod
    def episode_decisions(cls) -> list:
        with cls.lock:
            return [d for d in cls.decisions if d.header.stamp.to_sec() >= cls.t_goal]

    @classmethod
    def keep(cls, where, item):
        with cls.lock:
            where.append(item)

    @staticmethod
    def range_of(plan: ScanPlan) -> float:
        """The range of the scan a plan is about: the offloaded one, else the robot's."""
        return plan.cloud_range if plan.offload else plan.robot_range

    def in_effect(self, t: float):
        """The plan published last before sim time t (None before the first)."""
        times = [s for s, _ in self.plans]
        i = bisect.bisect_right(times, t)
        return self.plans[i - 1][1] if i else None

    def near(self, t: float, margin: float = RANGE_LAG) -> list:
        """The plans in effect at some time within ``margin`` of sim time t."""
        times = [s for s, _ in self.plans]
        lo, hi = bisect.bisect_right(times, t - margin), bisect.bisect_right(times, t + margin)
        first = self.in_effect(t - margin)
        return ([first] if first is not None else []) + [p for _, p in self.plans[lo:hi]]

    def test_the_agent_publishes_the_oracles_range(self):
        with self.lock:
            ranges = [self.range_of(p) for _, p in self.plans]
        decisions = self.episode_decisions()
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
        for _, p in self.plans:     # the robot maps its own scan, at most its range, whatever goes up
            self.assertLessEqual(p.robot_range, ROBOT_RANGE + 1e-6)
            self.assertEqual(p.offload, p.cloud_range > ROBOT_RANGE, (p.offload, p.cloud_range))
            if not p.offload:
                self.assertEqual(p.cloud_range, 0.0)

    def test_the_clipped_scans_match_the_range_in_effect(self):
        with self.lock:
            local = list(self.local)
            # offloaded from the goal on, once the plan made before it has given way (a decision period)
            cloud = [m for m in self.cloud if m.header.stamp.to_sec() >= self.t_goal + RANGE_LAG]
        checked_local = []      # (range_max, the range in effect at its stamp, those within RANGE_LAG)
        for m in local:
            t = m.header.stamp.to_sec()
            if t > self.plans[0][0] + RANGE_LAG:
                checked_local.append((m.range_max, self.in_effect(t).robot_range,
                                      {p.robot_range for p in self.near(t)}))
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
        offloaded = {round(p.cloud_range, 4) for _, p in self.plans if p.offload}
        for m in cloud:
            # the range of an offloading plan in effect when the scan was taken: cloud_link applies a
            # plan's routing and range together, so never a plan's robot range nor another plan's range
            t = m.header.stamp.to_sec()
            around = {round(p.cloud_range, 4) for p in self.near(t) if p.offload}
            self.assertIn(round(m.range_max, 4), offloaded, "a cloud scan at a range no offloading plan chose")
            self.assertIn(round(m.range_max, 4), around, f"a cloud scan at {t:.2f} s: not the range of an "
                          f"offloading plan in effect within {RANGE_LAG} s ({sorted(around)})")
            self.assertGreater(m.range_max, ROBOT_RANGE)
            self.assertLess(m.range_max, 12.0, "clipped below the full 12 m: the wall is near")
            finite = [r for r in m.ranges if r == r and abs(r) != float("inf")]
            self.assertTrue(all(r < m.range_max for r in finite))


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "scan_range_graph", ScanRangeGraph)
