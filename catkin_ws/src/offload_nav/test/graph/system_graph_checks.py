#!/usr/bin/env python3
"""rostest checks of the full system through NavigationEnvROS (launched by system.test)."""
import math
import subprocess
import unittest

import rospy
import rostest
from nav_msgs.msg import OccupancyGrid, Odometry

from offload_nav.core.episode import run_episode
from offload_nav.core.geometry import quat_to_yaw, wrap_angle
from offload_nav.core.paths import package_dir, resolve
from offload_nav.nodes.ros_env import NavigationEnvROS
from offload_nav.offload.baselines import AllCloud, make_policy
from offload_nav.world import load_world

SHIPPED = str(package_dir() / "models" / "offload_ddqn.pt")
RESULTS = {}


def run(env, policy, on_step=None):
    return run_episode(env, policy, on_step=on_step).summary


class SystemGraph(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("system_graph_checks")
        cls.env = NavigationEnvROS(load_world(resolve("dead_end.yaml", "worlds")), max_episode_time=120.0)

    def test_1_shipped_policy_reaches_the_goal(self):
        ep = run(self.env, make_policy(SHIPPED))
        RESULTS["learned"] = ep
        print(f"shipped policy: success {ep['success']} in {ep['sim_time']:.1f} s, {ep['cloud_queries']} queries, "
              f"{ep['collisions']} collisions", flush=True)
        self.assertTrue(ep["success"], f"the shipped policy did not reach the goal: {ep}")
        # collisions: printed above, not asserted (see navigation_dead_end_checks.py on controller lag)
        self.assertGreater(ep["cloud_queries"], 0)

    def test_2_all_robot_does_worse(self):
        ep = run(self.env, make_policy("all-robot"))
        learned = RESULTS.get("learned")
        print(f"all-robot: success {ep['success']} in {ep['sim_time']:.1f} s", flush=True)
        self.assertEqual(ep["cloud_queries"], 0)
        if learned is not None and learned["success"]:
            self.assertTrue(not ep["success"] or ep["sim_time"] > 1.3 * learned["sim_time"],
                            f"all-robot {ep['sim_time']:.1f} s vs learned {learned['sim_time']:.1f} s")

    def test_3_cloud_slam_killed_mid_run_is_survived(self):
        maps = []
        rospy.Subscriber("cloud_map", OccupancyGrid, lambda m: maps.append(rospy.Time.now().to_sec()), queue_size=5)
        truth = []
        rospy.Subscriber("ground_truth/odom", Odometry,
                         lambda m: truth.append((rospy.Time.now().to_sec(), m.pose.pose.position.x,
                                                 m.pose.pose.position.y, quat_to_yaw(
                                                     m.pose.pose.orientation.x, m.pose.pose.orientation.y,
                                                     m.pose.pose.orientation.z, m.pose.pose.orientation.w))),
                         queue_size=50)
        state = {"killed_at": None, "respawned": False}

        def on_step(env, info):
            t = rospy.Time.now().to_sec()
            if state["killed_at"] is None and env.costs.steps == 8:
                subprocess.run(["rosnode", "kill", "/cloud_slam"], check=False, capture_output=True)
                state["killed_at"] = t
        ep = run(self.env, AllCloud(), on_step)
        self.assertIsNotNone(state["killed_at"], "the episode ended before cloud_slam was killed")
        k = state["killed_at"]
        # motion over 6 s: distance driven plus turning (the kill may come as the robot turns in place at
        # a corner); a robot that stopped when cloud_slam died does neither (max_vel_x 0.5: up to 3 m)
        moved = [(x, y, yaw) for (t, x, y, yaw) in truth if k <= t <= k + 6.0]
        self.assertGreater(len(moved), 10)
        driven = sum(math.dist(a[:2], b[:2]) for a, b in zip(moved, moved[1:]))
        turned = sum(abs(wrap_angle(b[2] - a[2])) for a, b in zip(moved, moved[1:]))
        self.assertTrue(driven > 0.3 or turned > 0.5, f"the robot stopped navigating when cloud_slam died "
                        f"({driven:.2f} m driven, {turned:.2f} rad turned in 6 s)")
        self.assertTrue(any(t > k + 2.5 for t in maps), "cloud maps did not resume after cloud_slam respawned")
        self.assertTrue(ep["success"], f"the run with cloud_slam killed did not reach the goal: {ep}")


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "system_graph", SystemGraph)
