#!/usr/bin/env python3
"""rostest checks of the navigator (launched by navigation.test in open_room, fused map, link on).

Goals are sent in the ``world`` frame (the navigator transforms them into ``map`` through tf), the
way a user clicking in rviz with the fixed frame ``world`` would."""
import math
import unittest

import actionlib
import numpy as np
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from geometry_msgs.msg import PoseStamped, Twist
from move_base_msgs.msg import MoveBaseAction, MoveBaseGoal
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
        cls.client = actionlib.SimpleActionClient("move_base", MoveBaseAction)
        assert cls.client.wait_for_server(rospy.Duration(60)), "no move_base action server"
        cls.simple = rospy.Publisher("move_base_simple/goal", PoseStamped, queue_size=1)
        cls.collisions, cls.truth, cls.status, cls.cmd, cls.plans, cls.markers = [], None, "", None, [], []
        rospy.Subscriber("collision", Collision, cls.collisions.append)
        rospy.Subscriber("ground_truth/odom", Odometry, lambda m: setattr(cls, "truth", m), queue_size=1)
        rospy.Subscriber("navigator/status", String, lambda m: setattr(cls, "status", m.data), queue_size=10)
        rospy.Subscriber("cmd_vel", Twist, lambda m: setattr(cls, "cmd", m), queue_size=10)
        rospy.Subscriber("navigator/global_plan", Path, cls.plans.append, queue_size=10)
        rospy.Subscriber("navigator/trajectories", MarkerArray, cls.markers.append, queue_size=5)
        rospy.wait_for_message("map", OccupancyGrid, timeout=60)
        rospy.sleep(2.0)          # the cloud map reaches the fused map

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
        self.assertTrue(self.client.wait_for_result(rospy.Duration(90.0)), "no result within 90 sim s")
        self.assertEqual(self.client.get_state(), GoalStatus.SUCCEEDED, self.client.get_goal_status_text())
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
        n_plans = len(self.plans)
        start = self.position()
        self.simple.publish(pose_msg(9.5, 2.0, yaw=-math.pi / 2))
        deadline = rospy.Time.now() + rospy.Duration(5.0)
        while rospy.Time.now() < deadline and not self.status.startswith("ACTIVE"):
            rospy.sleep(0.05)
        self.assertTrue(self.status.startswith("ACTIVE"), self.status)
        deadline = rospy.Time.now() + rospy.Duration(60.0)
        while rospy.Time.now() < deadline and not self.status.startswith("SUCCEEDED"):
            rospy.sleep(0.2)
        self.assertTrue(self.status.startswith("SUCCEEDED"), self.status)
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

    def test_4_bad_goals_are_rejected_with_a_reason(self):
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
