#!/usr/bin/env python3
"""rostest check (parity.test): one episode of the shipped policy through the graph and through the
fast env agree (offload_nav.offload.parity)."""
import unittest

import rospy
import rostest

from offload_nav.core.episode import run_episode
from offload_nav.core.paths import package_dir, resolve
from offload_nav.nodes.ros_env import NavigationEnvROS
from offload_nav.offload.baselines import make_policy
from offload_nav.offload.env import EnvConfig, OffloadNavEnv
from offload_nav.offload.parity import METRICS, compare, failures
from offload_nav.world import load_world

SHIPPED = str(package_dir() / "models" / "offload_ddqn.pt")
WORLD = "dead_end.yaml"


class Parity(unittest.TestCase):
    def test_one_episode_agrees(self):
        rospy.init_node("parity_checks")
        ros_env = NavigationEnvROS(load_world(resolve(WORLD, "worlds")), service_timeout=60.0)
        ros = run_episode(ros_env, make_policy(SHIPPED), seed=0).summary
        fast_env = OffloadNavEnv(EnvConfig(worlds=[WORLD]))
        fast = run_episode(fast_env, make_policy(SHIPPED), seed=0).summary
        fast_env.close()
        ratios = compare([fast], [ros])
        print("parity (ROS / fast env): " + ", ".join(f"{m} {ros[m]} / {fast[m]} = {ratios[m]:.3f}" for m in METRICS),
              flush=True)
        self.assertTrue(fast["success"], f"the shipped policy failed in the fast env: {fast}")
        self.assertEqual(failures(ratios), [], f"ROS {ros}\nfast env {fast}")


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "parity", Parity)
