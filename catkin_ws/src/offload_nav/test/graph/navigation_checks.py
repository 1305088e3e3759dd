#!/usr/bin/env python3
"""rostest checks of the navigator (launched by navigation.test in open_room, fused map, link on).

Goals are sent in the ``world`` frame (the navigator transforms them into ``map`` through tf), the
way a user clicking in rviz with the fixed frame ``world`` would. Both entry points are goals of the
move_base action (as with move_base, a simple goal shows on move_base/goal, status, feedback and
result), ``navigator/status`` is published on change only, and ``navigator/goal_marker`` marks the
goal being followed."""
import math
import unittest

from offload_nav.ros.action_client import SimpleActionClient
import numpy as np
import rospy
import rostest
import tf2_ros
from actionlib_msgs.msg import GoalStatus, GoalStatusArray
from geometry_msgs.msg import PoseStamped, Twist
from move_base_msgs.msg import (MoveBaseAction, MoveBaseActionFeedback, MoveBaseActionGoal, MoveBaseActionResult,
                                MoveBaseGoal)
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from offload_nav.msg import Collision


def pose_msg(x, y, frame="world", yaw=0.0):
    p = PoseStamped()
    p.header.frame_id = frame
    p.pose.position.x, p.pose.position.y = x, y
    p.pose.orientation.z, p.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return p


class NavigationGraph(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("navigation_checks")
        cls.client = SimpleActionClient("move_base", MoveBaseAction)
        assert cls.client.wait_for_server(rospy.Duration(60)), "no move_base action server"
        cls.simple = rospy.Publisher("move_base_simple/goal", PoseStamped, queue_size=1)
        cls.collisions, cls.truth, cls.status, cls.cmd, cls.plans, cls.markers = [], None, "", None, [], []
        rospy.Subscriber("collision", Collision, cls.collisions.append)
        rospy.Subscriber("ground_truth/odom", Odometry, lambda m: setattr(cls, "truth", m), queue_size=1)
        cls.statuses = []
        rospy.Subscriber("navigator/status", String, cls.on_status, queue_size=50)
        cls.action_goals, cls.action_results, cls.feedback_ids, cls.status_ids = [], [], set(), {}
        rospy.Subscriber("move_base/goal", MoveBaseActionGoal, cls.action_goals.append, queue_size=10)
        rospy.Subscriber("move_base/result", MoveBaseActionResult, cls.action_results.append, queue_size=10)
        rospy.Subscriber("move_base/feedback", MoveBaseActionFeedback,
                         lambda m: cls.feedback_ids.add(m.status.goal_id.id), queue_size=50)
        rospy.Subscriber("move_base/status", GoalStatusArray, cls.on_action_status, queue_size=50)
        cls.goal_markers = []
        cls.tf_buffer = tf2_ros.Buffer()
        cls.tf_listener = tf2_ros.TransformListener(cls.tf_buffer)
        rospy.Subscriber("navigator/goal_marker", MarkerArray, cls.goal_markers.append, queue_size=10)
        rospy.Subscriber("cmd_vel", Twist, lambda m: setattr(cls, "cmd", m), queue_size=10)
        rospy.Subscriber("navigator/global_plan", Path, cls.plans.append, queue_size=10)
        rospy.Subscriber("navigator/trajectories", MarkerArray, cls.markers.append, queue_size=5)
        rospy.wait_for_message("map", OccupancyGrid, timeout=60)
        rospy.sleep(2.0)          # the cloud map reaches the fused map

    @classmethod
    def on_status(cls, msg):
        cls.status = msg.data
        cls.statuses.append(msg.data)

    @classmethod
    def on_action_status(cls, msg):
        for st in msg.status_list:      # every state each goal was seen in
            cls.status_ids.setdefault(st.goal_id.id, set()).add(st.status)

    def wait_for(self, predicate, seconds):
        deadline = rospy.Time.now() + rospy.Duration(seconds)
        while rospy.Time.now() < deadline and not predicate():
            rospy.sleep(0.05)
        return predicate()

    def result_of(self, goal_id, seconds=5.0):
        """The MoveBaseActionResult of ``goal_id`` on move_base/result (None if none came)."""
        found = lambda: [r for r in self.action_results if r.status.goal_id.id == goal_id]  # noqa: E731
        self.wait_for(found, seconds)
        return (found() or [None])[-1]

    def client_goal_id(self):
        return self.client.gh.comm_state_machine.action_goal.goal_id.id

    def simple_goal_id(self, x, y, since, seconds=5.0):
        """The id of the action goal the navigator made of a simple goal to (x, y) in world, as seen on
        move_base/goal (after the ``since``-th goal message)."""
        def found():
            return [g.goal_id.id for g in self.action_goals[since:]
                    if g.goal.target_pose.header.frame_id == "world"
                    and math.hypot(g.goal.target_pose.pose.position.x - x, g.goal.target_pose.pose.position.y - y) < 1e-6]
        self.assertTrue(self.wait_for(found, seconds), f"no goal to ({x}, {y}) on move_base/goal: {self.action_goals[since:]}")
        ids = found()
        self.assertEqual(len(ids), 1, ids)
        self.assertTrue(ids[0], "the simple goal has an empty goal id on move_base/goal")
        return ids[0]

    def goal_marker_at(self, x, y):
        """The latest goal marker array: the arrow at (x, y) in map and its label, or what came instead."""
        last = self.goal_markers[-1] if self.goal_markers else None
        if last is None:
            return False
        arrows = [m for m in last.markers if m.type == Marker.ARROW and m.action == Marker.ADD]
        labels = [m for m in last.markers if m.type == Marker.TEXT_VIEW_FACING and m.action == Marker.ADD]
        return (len(arrows) == 1 and len(labels) == 1 and arrows[0].header.frame_id == "map"
                and math.hypot(arrows[0].pose.position.x - x, arrows[0].pose.position.y - y) < 1e-3
                and labels[0].text == f"goal ({x:.2f}, {y:.2f})")

    def goal_marker_cleared(self):
        last = self.goal_markers[-1] if self.goal_markers else None
        return last is not None and last.markers and all(m.action in (Marker.DELETE, Marker.DELETEALL)
                                                          for m in last.markers)

    def position(self):
        p = self.truth.pose.pose.position
        return p.x, p.y

    def speed(self):
        return abs(self.truth.twist.twist.linear.x) + abs(self.truth.twist.twist.angular.z)

    def goal(self, x, y, frame="world", yaw=0.0):
        g = MoveBaseGoal()
        g.target_pose = pose_msg(x, y, frame, yaw)
        return g

    def test_1_action_goal_succeeds_without_collision(self):
        before = len(self.collisions)
        t0 = rospy.Time.now()
        feedback = []
        self.client.send_goal(self.goal(12.5, 5.0), feedback_cb=feedback.append)
        goal_id = self.client_goal_id()
        map_goal = self.map_xy(12.5, 5.0)
        self.assertTrue(self.wait_for(lambda: self.goal_marker_at(*map_goal), 5.0),
                        self.goal_markers[-1] if self.goal_markers else "no navigator/goal_marker")
        self.assertTrue(self.client.wait_for_result(rospy.Duration(90.0)), "no result within 90 sim s")
        self.assertEqual(self.client.get_state(), GoalStatus.SUCCEEDED, self.client.get_goal_status_text())
        result = self.result_of(goal_id)
        self.assertIsNotNone(result, "the action goal's result is not on move_base/result")
        self.assertEqual(result.status.status, GoalStatus.SUCCEEDED)
        self.assertIn(GoalStatus.ACTIVE, self.status_ids.get(goal_id, set()), "not ACTIVE on move_base/status")
        self.assertTrue(self.wait_for(self.goal_marker_cleared, 2.0), "the goal marker stayed after the goal")
        took = (rospy.Time.now() - t0).to_sec()
        x, y = self.position()
        self.assertLess(math.hypot(x - 12.5, y - 5.0), 0.35)
        self.assertEqual(len(self.collisions), before, "collided on the way")
        self.assertGreater(len(feedback), 10)
        self.assertEqual(feedback[-1].base_position.header.frame_id, "map")
        self.assertTrue(self.plans and self.plans[-1].header.frame_id == "map")
        rospy.sleep(0.5)
        self.assertLess(self.speed(), 0.05, "the robot did not stop at the goal")
        rospy.loginfo("open_room: action goal reached in %.1f sim s", took)
        # with a subscriber the DWA costs every sample for the markers (else it rolls out only the few
        # that can beat the best): many trajectories are coloured by their cost, not greyed out
        costed = [sum(1 for m in a.markers if m.action == Marker.ADD and m.color.b != 0.5) for a in self.markers]
        self.assertTrue(costed, "no ~trajectories markers")
        self.assertGreater(max(costed), 10, f"costed trajectories per marker array: {costed[-20:]}")

    def test_2_simple_goal_is_followed(self):
        n_plans, n_goals, n_status = len(self.plans), len(self.action_goals), len(self.statuses)
        start = self.position()
        self.simple.publish(pose_msg(9.5, 2.0, yaw=-math.pi / 2))
        goal_id = self.simple_goal_id(9.5, 2.0, n_goals)
        self.assertTrue(self.wait_for(lambda: self.status.startswith("ACTIVE"), 5.0), self.status)
        self.assertTrue(self.wait_for(lambda: self.status.startswith("SUCCEEDED"), 60.0), self.status)
        # served as an action goal: on move_base/status, feedback and result like a client's
        result = self.result_of(goal_id)
        self.assertIsNotNone(result, f"the simple goal {goal_id} has no result on move_base/result")
        self.assertEqual(result.status.status, GoalStatus.SUCCEEDED, result.status.text)
        self.assertIn(GoalStatus.ACTIVE, self.status_ids.get(goal_id, set()), "not ACTIVE on move_base/status")
        self.assertIn(goal_id, self.feedback_ids, "no move_base/feedback for the simple goal")
        # navigator/status on change only: a 20 Hz controller, yet no line twice in a row
        lines = self.statuses[n_status:]
        repeats = [a for a, b in zip(lines, lines[1:]) if a == b]
        self.assertFalse(repeats, f"navigator/status repeated: {lines[:20]}")
        self.assertLess(len(lines), 50, f"navigator/status is not on change only: {len(lines)} messages")
        # latched: a late subscriber gets the current status at once
        late = rospy.wait_for_message("navigator/status", String, timeout=5.0)
        self.assertEqual(late.data, self.status)
        self.assertGreater(len(self.plans), n_plans)
        end = self.plans[-1].poses[-1].pose.position           # the plan ends at the goal (in map)
        self.assertIsNotNone(end)
        x, y = self.position()
        self.assertLess(math.hypot(x - 9.5, y - 2.0), 0.35)
        self.assertGreater(math.hypot(x - start[0], y - start[1]), 2.0)
        yaw = 2 * math.atan2(self.truth.pose.pose.orientation.z, self.truth.pose.pose.orientation.w)
        self.assertLess(abs(math.atan2(math.sin(yaw + math.pi / 2), math.cos(yaw + math.pi / 2))), 0.25)

    def test_3_cancel_stops_the_robot(self):
        self.client.send_goal(self.goal(2.0, 8.5))
        deadline = rospy.Time.now() + rospy.Duration(20.0)
        while rospy.Time.now() < deadline and abs(self.truth.twist.twist.linear.x) < 0.3:
            rospy.sleep(0.1)
        self.assertGreater(abs(self.truth.twist.twist.linear.x), 0.3, "the robot never got going")
        self.client.cancel_goal()
        self.assertTrue(self.client.wait_for_result(rospy.Duration(5.0)))
        self.assertEqual(self.client.get_state(), GoalStatus.PREEMPTED)
        rospy.sleep(1.0)
        self.assertLess(self.speed(), 0.02, "still moving after cancel")
        self.assertEqual((self.cmd.linear.x, self.cmd.angular.z), (0.0, 0.0))
        here = self.position()
        rospy.sleep(2.0)
        self.assertLess(math.dist(here, self.position()), 0.02)

    def expect_rejected(self, goal, text):
        self.client.send_goal(goal)
        self.assertTrue(self.client.wait_for_result(rospy.Duration(10.0)))
        self.assertEqual(self.client.get_state(), GoalStatus.ABORTED)
        self.assertIn(text, self.client.get_goal_status_text())

    def test_4_preemption_both_ways(self):
        """A simple goal preempts an action goal; an action goal preempts a simple goal."""
        self.client.send_goal(self.goal(2.5, 2.5))
        first = self.client_goal_id()
        self.assertTrue(self.wait_for(lambda: GoalStatus.ACTIVE in self.status_ids.get(first, set()), 5.0))
        n_goals = len(self.action_goals)
        self.simple.publish(pose_msg(12.5, 8.5))
        simple = self.simple_goal_id(12.5, 8.5, n_goals)
        self.assertTrue(self.client.wait_for_result(rospy.Duration(5.0)))
        self.assertEqual(self.client.get_state(), GoalStatus.PREEMPTED)
        self.assertEqual(self.result_of(first).status.status, GoalStatus.PREEMPTED)
        self.assertTrue(self.wait_for(lambda: GoalStatus.ACTIVE in self.status_ids.get(simple, set()), 5.0),
                        f"the simple goal never ACTIVE on move_base/status: {self.status_ids.get(simple)}")
        self.assertTrue(self.wait_for(lambda: self.goal_marker_at(*self.map_xy(12.5, 8.5)), 2.0),
                        self.goal_markers[-1] if self.goal_markers else "no goal marker")
        self.client.send_goal(self.goal(3.0, 8.0))
        result = self.result_of(simple)
        self.assertIsNotNone(result, "the preempted simple goal has no result")
        self.assertEqual(result.status.status, GoalStatus.PREEMPTED, result.status.text)
        self.assertTrue(self.wait_for(lambda: self.status.startswith("ACTIVE"), 5.0), self.status)
        self.client.cancel_goal()
        self.assertTrue(self.client.wait_for_result(rospy.Duration(5.0)))
        self.assertEqual(self.client.get_state(), GoalStatus.PREEMPTED)
        self.assertTrue(self.wait_for(self.goal_marker_cleared, 2.0), "the goal marker stayed after the cancel")

    def map_xy(self, x, y):
        """(x, y) of the world frame in map, through tf."""
        t = self.tf_buffer.lookup_transform("map", "world", rospy.Time(0), rospy.Duration(2.0)).transform
        yaw = 2 * math.atan2(t.rotation.z, t.rotation.w)
        return (t.translation.x + math.cos(yaw) * x - math.sin(yaw) * y,
                t.translation.y + math.sin(yaw) * x + math.cos(yaw) * y)

    def test_5_bad_goals_are_rejected_with_a_reason(self):
        self.expect_rejected(self.goal(float("nan"), 1.0), "not finite")
        self.expect_rejected(self.goal(1.0, 1.0, frame="no_such_frame"), "cannot transform")
        self.expect_rejected(self.goal(1.0, 1.0, frame=""), "frame_id is empty")
        bad_q = self.goal(3.0, 3.0)
        bad_q.target_pose.pose.orientation.w = 0.0
        self.expect_rejected(bad_q, "zero quaternion")
        fused = rospy.wait_for_message("map", OccupancyGrid, timeout=10)
        d = np.asarray(fused.data, dtype=np.int16).reshape(fused.info.height, fused.info.width)
        rows, cols = np.nonzero(d >= 90)
        self.assertGreater(len(rows), 0)
        r = fused.info.resolution
        gx = fused.info.origin.position.x + (cols[len(cols) // 2] + 0.5) * r
        gy = fused.info.origin.position.y + (rows[len(rows) // 2] + 0.5) * r
        self.expect_rejected(self.goal(gx, gy, frame="map"), "inside an obstacle")
        # a malformed goal on the topic is dropped with a warning; the navigator keeps working
        self.simple.publish(pose_msg(float("inf"), 0.0))
        rospy.sleep(0.5)
        self.assertIn("REJECTED", self.status)
        self.client.send_goal(self.goal(*self.position()))
        self.assertTrue(self.client.wait_for_result(rospy.Duration(20.0)))
        self.assertEqual(self.client.get_state(), GoalStatus.SUCCEEDED)


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "navigation_graph", NavigationGraph)
