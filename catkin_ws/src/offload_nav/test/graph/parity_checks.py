#!/usr/bin/env python3
"""rostest check (parity.test): one episode of the shipped policy through the graph and through the
fast env agree (offload_nav.offload.parity)."""
import unittest

import rospy
import rostest

from offload_nav.core.episode import run_episode
from offload_nav.core.paths import package_dir, resolve
from offload_nav.offload.baselines import make_policy
from offload_nav.offload.env import EnvConfig, OffloadNavEnv
from offload_nav.offload.parity import METRICS, compare, failures
from offload_nav.ros.ros_env import NavigationEnvROS
from offload_nav.world import load_world

SHIPPED = str(package_dir() / "models" / "offload_ddqn.pt")
WORLD = "open_room.yaml"


class Parity(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("parity_checks")
        cls.ros_env = NavigationEnvROS(load_world(resolve(WORLD, "worlds")), service_timeout=60.0)
        cls.ros_env.warm_up()
        cls.fast_env = OffloadNavEnv(EnvConfig(worlds=[WORLD]))

    @classmethod
    def tearDownClass(cls):
        cls.fast_env.close()

    def agree(self, policy: str):
        """One episode each way; a ROS episode that disagrees is played once more (the graph is not
        deterministic: a late cloud map can change the path), and the second must agree."""
        fast = run_episode(self.fast_env, make_policy(policy), seed=0).summary
        self.assertTrue(fast["success"], f"{policy} failed in the fast env: {fast}")
        for attempt in (1, 2):
            ros = run_episode(self.ros_env, make_policy(policy), seed=0).summary
            ratios = compare([fast], [ros])
            print(f"parity of {policy}, attempt {attempt} (ROS / fast env): " +
                  ", ".join(f"{m} {ros[m]} / {fast[m]} = {ratios[m]:.3f}" for m in METRICS), flush=True)
            if not failures(ratios):
                return
        self.assertEqual(failures(ratios), [], f"ROS {ros}\nfast env {fast}")

    def test_1_the_shipped_policy_agrees(self):
        self.agree(SHIPPED)

    def test_2_the_heuristic_agrees_after_a_reset(self):
        self.agree("heuristic")


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "parity", Parity)
