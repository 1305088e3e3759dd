#!/usr/bin/env python3
"""rostest checks of the operator's override (launched by operator.test).

This node is the rest of the graph for the offload agent: /clock (sim time = 100 s + 2 x wall time), tf
map -> base_link (the robot driving east at 0.5 m/s), link_state (up, a live cloud, unless the test
takes it down), scan_local, the goal, and a collision on demand. The agent runs all-robot, so every
forced cloud disagrees with the policy and is a correction."""
import json
import math
import os
import subprocess
import sys
import threading
import time
import unittest
from pathlib import Path

import numpy as np
import rospy
import rostest
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import InteractiveMarkerFeedback, InteractiveMarkerInit

from offload_nav.msg import Collision, LinkState, OffloadDecision, OperatorCommand
from offload_nav.offload import mdp
from offload_nav.offload.corrections import read_corrections
from offload_nav.ros import convert
from offload_nav.srv import SetOperator

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # test/: the helpers in test/support
from support.fault_helpers import Recorder, wait_for_subscribers  # noqa: E402

T0, RATE, SPEED = 100.0, 2.0, 0.5
GOAL = (12.0, 0.0)
OPERATOR = str(Path(__file__).resolve().parents[2] / "scripts" / "operator")


class FakeGraph:
    """The inputs of the agent's state, published from a thread (see the module docstring)."""

    def __init__(self):
        self.wall0 = time.monotonic()
        self.link_up = True
        self.clock = rospy.Publisher("/clock", Clock, queue_size=10)
        self.tf = rospy.Publisher("/tf", TFMessage, queue_size=10)
        self.link = rospy.Publisher("link_state", LinkState, queue_size=10)
        self.scan = rospy.Publisher("scan_local", LaserScan, queue_size=10)
        self.collision = rospy.Publisher("collision", Collision, queue_size=10)
        self.collisions = 0
        threading.Thread(target=self.run, daemon=True).start()

    def now(self) -> float:
        return T0 + RATE * (time.monotonic() - self.wall0)

    def run(self):
        self.last = 0.0
        while not rospy.is_shutdown():
            try:
                self.step()
            except rospy.ROSException:      # the publishers closed by the shutdown under way
                return
            time.sleep(0.001)

    def step(self):
        t = self.now()
        self.clock.publish(Clock(rospy.Time.from_sec(t)))
        if t - self.last >= 0.1:      # 10 Hz of sim time
            self.last = t
            stamp = rospy.Time.from_sec(t)
            x = min(SPEED * (t - T0), 11.0)
            self.tf.publish(TFMessage([convert.transform(stamp, "map", "base_link", x, 0.0, 0.0)]))
            ls = LinkState(up=self.link_up, offloading=False, cloud_available=True, distance=5.0,
                           distance_to_edge=3.0 if self.link_up else -1.0,
                           capacity_bps=1e7 if self.link_up else 0.0)
            ls.header.stamp, ls.header.frame_id = stamp, "world"
            self.link.publish(ls)
            scan = convert.laser_scan(stamp, "laser", np.full(720, 1.2, dtype=np.float32),
                                      -math.pi, 2 * math.pi / 720, 0.15, 1.2, 0.1)
            self.scan.publish(scan)

    def collide(self):
        self.collisions += 1
        c = Collision(count=self.collisions)
        c.header.stamp, c.header.frame_id = rospy.Time.from_sec(self.now()), "world"
        self.collision.publish(c)


def operator(*args, timeout=30):
    return subprocess.run([OPERATOR, *args], capture_output=True, text=True, timeout=timeout)


class OperatorGraph(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("operator_checks")
        cls.graph = FakeGraph()
        cls.decisions = Recorder("offload_agent/decision", OffloadDecision)
        cls.topic = rospy.Publisher("offload_agent/operator", OperatorCommand, queue_size=10)
        cls.feedback = rospy.Publisher("operator_marker/feedback", InteractiveMarkerFeedback, queue_size=10)
        goal = cls.goal_pub = rospy.Publisher("move_base_simple/goal", PoseStamped, queue_size=1, latch=True)
        wait_for_subscribers(goal, 1)
        g = PoseStamped()
        g.header.frame_id, g.header.stamp = "map", rospy.Time.from_sec(cls.graph.now())
        g.pose.position.x, g.pose.position.y, g.pose.orientation.w = GOAL[0], GOAL[1], 1.0
        goal.publish(g)
        wait_for_subscribers(cls.topic, 1)
        wait_for_subscribers(cls.graph.collision, 1)
        rospy.wait_for_service("offload_agent/set_operator", timeout=30)
        cls.service = rospy.ServiceProxy("offload_agent/set_operator", SetOperator)
        cls.wait_decisions(lambda d: True, 2)
        cls.log = Path(rospy.get_param("offload_agent/corrections_log"))

    @classmethod
    def tearDownClass(cls):
        # the launch file's /tmp/<anon>/corrections.jsonl: this run's alone
        if cls.log.parent.name.startswith("offload_nav_operator_test") and cls.log.exists():
            cls.log.unlink()
            cls.log.parent.rmdir()

    @classmethod
    def wait_decisions(cls, pred, count, wall_timeout=20.0):
        """The decisions after now, once ``count`` of them satisfy ``pred`` in a row (or the timeout)."""
        t0 = cls.graph.now()
        deadline = time.monotonic() + wall_timeout
        while time.monotonic() < deadline:
            new = cls.decisions.since(t0)
            if len(new) >= count and all(pred(d) for d in new[-count:]):
                return new
            time.sleep(0.05)
        return cls.decisions.since(t0)

    def assert_policy_decides(self, what):
        new = self.wait_decisions(lambda d: not d.operator_override, 2)
        self.assertTrue(new and not new[-1].operator_override, f"{what}: still overridden: "
                        f"{[d.reason for d in new[-3:]]}")
        d = new[-1]
        self.assertEqual((d.action, d.choice, d.policy_choice), (0, 0, 0))
        self.assertFalse(d.reason.startswith("operator:"), d.reason)

    def test_1_cli_override_bad_commands_expiry(self):
        self.assert_policy_decides("at start")
        self.assertTrue(math.isnan(self.decisions.last().margin), "all-robot is a rule: no margin")
        out = operator("cloud", "--for", "12", "--reason", "test cloud")
        self.assertEqual(out.returncode, 0, out.stdout + out.stderr)
        self.assertIn("accepted: override: cloud for 12 s (test cloud)", out.stdout)
        held = self.wait_decisions(lambda d: d.operator_override, 2)
        d = held[-1]
        self.assertTrue(d.operator_override, [x.reason for x in held[-3:]])
        self.assertEqual((d.action, d.choice, d.policy_choice, d.choice_name), (1, 1, 0, "cloud"))
        self.assertTrue(d.reason.startswith("operator: cloud for "), d.reason)
        self.assertIn("(test cloud); the policy chose robot", d.reason)
        self.graph.collide()            # during a corrected step: its outcome counts it

        # bad commands are refused with the reason and change nothing
        res = self.service("fly", 10.0, "")
        self.assertFalse(res.accepted)
        self.assertIn("unknown action 'fly'", res.message)
        res = self.service("robot", -1.0, "")
        self.assertFalse(res.accepted)
        self.assertIn("negative", res.message)
        self.topic.publish(OperatorCommand(action="robot", duration=-1.0, reason="bad"))
        self.topic.publish(OperatorCommand(action="fly", duration=5.0, reason="bad"))
        out = operator("robot", "--for", "99999")
        self.assertEqual(out.returncode, 2, out.stdout + out.stderr)
        self.assertIn("refused", out.stderr)
        self.assertIn("max_override", out.stderr)
        after = self.wait_decisions(lambda d: True, 1)
        self.assertTrue(after and after[-1].operator_override and after[-1].action == 1,
                        [x.reason for x in after])
        self.assertIn("(test cloud)", after[-1].reason)
        out = operator("cloud", "--for", "5", "--agent", "/nobody", "--timeout", "1")
        self.assertEqual(out.returncode, 1, out.stdout + out.stderr)
        self.assertIn("no offload agent answers on /nobody/set_operator", out.stderr)

        # the 12 s expire: the policy again
        self.assert_policy_decides("after the expiry")

    def test_2_rviz_menu_fault_and_release(self):
        init = rospy.wait_for_message("operator_marker/update_full", InteractiveMarkerInit, timeout=20)
        marker = [m for m in init.markers if m.name == "operator"]
        self.assertTrue(marker, [m.name for m in init.markers])
        self.assertEqual(marker[0].header.frame_id, "base_link")
        entries = {e.id: e for e in marker[0].menu_entries}
        titles = [(entries[e.parent_id].title if e.parent_id else "", e.title) for e in entries.values()]
        for action in ("cloud", "robot"):
            for length in ("10 s", "30 s", "until released"):
                self.assertIn((f"force {action}", length), titles)
        self.assertIn(("", "release"), titles)
        until = [e.id for e in entries.values() if e.title == "until released"
                 and entries[e.parent_id].title == "force cloud"][0]
        fb = InteractiveMarkerFeedback(marker_name="operator", event_type=InteractiveMarkerFeedback.MENU_SELECT,
                                       menu_entry_id=until, client_id="operator_checks")
        fb.header.frame_id = "base_link"
        self.feedback.publish(fb)
        held = self.wait_decisions(lambda d: d.operator_override and d.action == 1, 2)
        self.assertTrue(held and held[-1].operator_override and held[-1].action == 1,
                        [x.reason for x in held[-3:]])
        self.assertTrue(held[-1].reason.startswith("operator: cloud until released (rviz menu)"), held[-1].reason)

        # faults still win: the link down makes the forced cloud robot, and the reason says so
        self.graph.link_up = False
        down = self.wait_decisions(lambda d: d.action == 0, 2)
        self.assertTrue(down and down[-1].action == 0, [x.reason for x in down[-3:]])
        self.assertTrue(down[-1].reason.startswith("operator: cloud until released"), down[-1].reason)
        self.assertIn("but link down", down[-1].reason)
        self.graph.link_up = True
        self.assertTrue(self.wait_decisions(lambda d: d.action == 1, 1)[-1].action == 1)

        out = operator("release")
        self.assertEqual(out.returncode, 0, out.stdout + out.stderr)
        self.assertIn("accepted: released cloud until released", out.stdout)
        self.assert_policy_decides("after the release")

    def test_3_corrections_log(self):
        overridden = [d for d in self.decisions.since(0) if d.operator_override and d.action == 1]
        self.assertGreaterEqual(len(overridden), 4)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:       # the last correction's outcome comes at the next decision
            lines = self.log.read_text().splitlines() if self.log.exists() else []
            records = [json.loads(line) for line in lines]
            kinds = [r["type"] for r in records]
            if kinds and kinds.count("correction") == kinds.count("outcome"):
                break
            time.sleep(0.2)
        self.assertTrue(self.log.read_bytes().endswith(b"\n"))
        corrections = [r for r in records if r["type"] == "correction"]
        outcomes = {r["id"]: r for r in records if r["type"] == "outcome"}
        # every overridden cloud decision, not those a fault made robot
        self.assertEqual(len(corrections), len(overridden), [d.reason for d in overridden])
        for c in corrections:
            self.assertEqual(len(c["state"]), mdp.STATE_SIZE)
            self.assertEqual(c["state_names"], list(mdp.STATE_NAMES))
            self.assertEqual((c["policy"], c["policy_action"], c["operator_action"]), ("all-robot", 0, 1))
            self.assertEqual((c["world"], c["source"], c["action_names"]), ("open_room", "ros", ["robot", "cloud"]))
            self.assertTrue(c["episode"].startswith("open_room/offload_agent/"), c["episode"])
            self.assertTrue(c["reason"].startswith("operator: cloud"), c["reason"])
            self.assertGreater(c["time"], T0)
            self.assertIn(c["id"], outcomes)
        self.assertEqual(len({c["episode"] for c in corrections}), 1, "one goal, one episode")
        for o in outcomes.values():
            self.assertEqual(len(o["next_state"]), mdp.STATE_SIZE)
            self.assertTrue(math.isfinite(o["reward"]), o)
        self.assertEqual(sum(o["collisions"] for o in outcomes.values()), 1)
        fb = read_corrections([self.log], state_size=mdp.STATE_SIZE, n_actions=2, state_names=mdp.STATE_NAMES)
        self.assertEqual(len(fb), len(corrections))
        self.assertTrue(all(f.has_transition and f.operator_action == 1 for f in fb))
        # a collision costs the collision weight: that step's reward is the lowest
        hit = [o for o in outcomes.values() if o["collisions"]][0]
        self.assertLess(hit["reward"], min(o["reward"] for o in outcomes.values() if not o["collisions"]))


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "operator_graph", OperatorGraph)
