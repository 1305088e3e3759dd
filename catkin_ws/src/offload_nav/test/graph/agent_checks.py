#!/usr/bin/env python3
"""rostest checks of the offload agent node (launched by agent.test)."""
import math
import subprocess
import sys
import time
import unittest
from pathlib import Path

import rospy
import rostest
from visualization_msgs.msg import MarkerArray

from offload_nav.msg import OffloadDecision, ScanPlan
from offload_nav.offload import mdp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # test/: the helpers in test/support
from support.fault_helpers import send_simple_goal  # noqa: E402


class AgentGraph(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("agent_checks")
        cls.decisions, cls.plans = [], []
        rospy.Subscriber("offload_agent/decision", OffloadDecision, cls.decisions.append, queue_size=50)
        rospy.Subscriber("scan_plan", ScanPlan, cls.plans.append, queue_size=50)
        cls.goal = send_simple_goal(6.0)
        cls.markers = rospy.wait_for_message("offload_agent/markers", MarkerArray, timeout=60)

    def test_decisions_carry_state_scores_and_drive_the_link(self):
        deadline = time.monotonic() + 60
        while len(self.decisions) < 5 and time.monotonic() < deadline:
            time.sleep(0.2)
        self.assertGreaterEqual(len(self.decisions), 5)
        d = self.decisions[-1]
        self.assertEqual(list(d.state_names), list(mdp.STATE_NAMES))
        self.assertEqual(len(d.state), mdp.STATE_SIZE)
        self.assertEqual(len(d.scores), 2, "the shipped DQN policy reports two Q-values")
        self.assertIn(d.action, (0, 1))
        # the time is reported, not bounded here (bench/env_speed.py measures it): a loaded core is slow
        self.assertTrue(all(math.isfinite(x.inference_ms) for x in self.decisions))
        self.assertTrue(d.reason)
        # the explanation: the shipped DQN's margin and the three features that pushed its choice most
        self.assertTrue(math.isfinite(d.margin) and d.margin >= 0.0, d.margin)
        self.assertEqual(len(d.top_features), 3)
        self.assertTrue(set(d.top_features) <= set(mdp.STATE_NAMES), d.top_features)
        self.assertEqual((len(d.top_values), len(d.top_attributions)), (3, 3))
        self.assertFalse(d.operator_override)
        self.assertTrue(all(x.policy_choice == x.choice for x in self.decisions if x.action == 1))
        rospy.sleep(0.5)
        plan, last = self.plans[-1], self.decisions[-1]
        self.assertEqual(plan.offload, last.action == 1)
        self.assertAlmostEqual(plan.cloud_range if plan.offload else plan.robot_range, last.scan_range, places=5)
        self.assertEqual(self.decisions[0].state[mdp.STATE_NAMES.index("cloud_staleness")], 1.0)

    def test_markers_show_trajectory_range_and_panel(self):
        ns = {m.ns for m in self.markers.markers}
        self.assertTrue({"trajectory", "network_range", "panel"} <= ns, ns)
        panel = [m for m in self.markers.markers if m.ns == "panel"][0]
        self.assertIn("s1_front_range", panel.text)
        self.assertIn("why: ", panel.text)
        # legible over the map: white text on a plate under it
        self.assertEqual((panel.color.r, panel.color.g, panel.color.b), (1.0, 1.0, 1.0))
        plates = [m for m in self.markers.markers if m.ns == "panel" and m.type == m.CUBE]
        self.assertEqual(len(plates), 1)
        plate = plates[0]
        self.assertLess(abs(plate.pose.position.x - panel.pose.position.x), 1e-6)
        self.assertLess(plate.pose.position.z, panel.pose.position.z)
        self.assertGreater(plate.scale.y, panel.scale.z * len(panel.text.splitlines()))

    def test_bad_policy_file_stops_the_node_at_start(self):
        nodes = subprocess.run(["rosnode", "list"], capture_output=True, text=True).stdout.split()
        self.assertIn("/offload_agent", nodes)
        self.assertNotIn("/bad/offload_agent", nodes)


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "agent_graph", AgentGraph)
