#!/usr/bin/env python3
"""rostest checks of faults in the full system (launched by faults.test: dead-end world, all-cloud policy).

One episode, faults one after the other while the robot drives to the goal: cloud_slam killed (respawned
by the launch), the link forced down (cloud_link ~force_down), 30 % extra message loss (~extra_loss)."""
import math
import subprocess
import sys
import unittest
from pathlib import Path

import rospy
import rostest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from offload_nav.core.paths import resolve
from offload_nav.msg import LinkState, OffloadDecision
from offload_nav.world import load_world

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # test/: the helpers in test/support
from support.fault_helpers import (NodeProcesses, Recorder, check_all_alive, now, path_length,  # noqa: E402
                                   sim_sleep, wait_until, world_goal_in_map)


class FaultsGraph(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("faults_checks")
        cls.link = Recorder("link_state", LinkState)
        cls.decisions = Recorder("offload_agent/decision", OffloadDecision)
        cls.maps = Recorder("cloud_map", OccupancyGrid, queue_size=10)
        cls.cloud_scans = Recorder("cloud/scan", LaserScan, queue_size=50)
        cls.truth = Recorder("ground_truth/odom", Odometry, queue_size=50)
        cls.status = Recorder("navigator/status", String)
        cls.goal_pub = rospy.Publisher("move_base_simple/goal", PoseStamped, queue_size=1, latch=True)
        ok = wait_until(lambda: cls.link.last() is not None and cls.link.last().cloud_available
                        and cls.status.last() is not None, 60, 90)
        assert ok, "the system did not come up (link_state with the cloud available, navigator status)"
        rospy.wait_for_message("map", OccupancyGrid, timeout=60)
        cls.procs = NodeProcesses()
        sim_sleep(2.0)
        goal = PoseStamped()
        goal.header.frame_id, goal.header.stamp = "map", rospy.Time.now()
        goal.pose.position.x, goal.pose.position.y = world_goal_in_map(load_world(resolve("dead_end.yaml", "worlds")))
        goal.pose.orientation.w = 1.0
        cls.goal_pub.publish(goal)
        cls.t_goal = now()
        assert wait_until(lambda: cls.status.last().data.startswith("ACTIVE"), 15), \
            f"the navigator did not take the goal: {cls.status.last()}"
        assert wait_until(lambda: any(d.action == 1 for d in cls.decisions.since(cls.t_goal))
                          and cls.maps.count(cls.t_goal) > 0, 20), "no cloud decisions and cloud maps after the goal"

    def test_1_cloud_slam_killed_and_respawned(self):
        k = now()
        out = subprocess.run(["rosnode", "kill", "/cloud_slam"], capture_output=True, text=True)
        self.assertIn("killed", out.stdout + out.stderr)
        unavailable = wait_until(lambda: [m for m in self.link.since(k) if not m.cloud_available], 10)
        self.assertTrue(unavailable, "cloud_link did not report the cloud unavailable after cloud_slam died")
        t_off = unavailable[0].header.stamp.to_sec()
        robot = wait_until(lambda: [d for d in self.decisions.since(t_off)
                                    if d.action == 0 and d.reason.startswith("cloud unavailable")], 5)
        self.assertTrue(robot, "the agent did not take the robot action saying the cloud is unavailable: "
                               f"{[d.reason for d in self.decisions.since(t_off)]}")
        sim_sleep(max(0.0, k + 3.0 - now()))
        moved = path_length(self.truth, k, k + 3.0)
        self.assertGreater(moved, 0.3, "the robot stopped navigating when cloud_slam died")
        # a respawn is wall-clock work (the process starts, loads MRPT): waited for in wall seconds
        back = wait_until(lambda: [m for m in self.link.since(t_off) if m.cloud_available], math.inf, 90.0)
        self.assertTrue(back, "the respawned cloud_slam was never seen available in 90 s")
        self.procs.respawned("/cloud_slam")
        t_back = back[0].header.stamp.to_sec()
        resumed = wait_until(lambda: any(d.action == 1 for d in self.decisions.since(t_back))
                             and [m for m in self.maps.since(t_back) if m.header.stamp.to_sec() > t_back], 20)
        self.assertTrue(resumed, "cloud decisions and cloud maps did not resume after cloud_slam respawned")
        print(f"cloud_slam killed at {k:.1f} s: unavailable at {t_off:.1f} s, back at {t_back:.1f} s; "
              f"robot moved {moved:.2f} m in the 3 s after", flush=True)
        check_all_alive(self, "faults_cloud_slam_killed", self.procs, faults=1)

    def test_2_link_forced_down_for_a_stretch(self):
        self.addCleanup(rospy.set_param, "cloud_link/force_down", False)   # also when a check below fails
        rospy.set_param("cloud_link/force_down", True)
        t_set = now()
        down = wait_until(lambda: [m for m in self.link.since(t_set) if not m.up], 5)
        self.assertTrue(down, "link_state did not go down with ~force_down")
        t_down = down[0].header.stamp.to_sec()
        sim_sleep(8.0)
        t_clear = now()
        rospy.set_param("cloud_link/force_down", False)
        late_maps = self.maps.count(t_down + 1.0, t_clear)
        self.assertEqual(late_maps, 0, "cloud maps arrived over a link forced down")
        during = self.decisions.since(t_down + 1.0, t_clear)
        self.assertGreaterEqual(len(during), 4)
        self.assertTrue(all(d.action == 0 and d.reason.startswith("link down") for d in during),
                        [(d.action, d.reason) for d in during])
        moved = path_length(self.truth, t_down, t_clear)
        self.assertGreater(moved, 0.5, "the robot did not keep moving on its own map while the link was down")
        up = wait_until(lambda: [m for m in self.link.since(t_clear) if m.up], 5)
        self.assertTrue(up, "the link did not come back up")
        resumed = wait_until(lambda: self.maps.count(t_clear) > 0, 10)
        self.assertTrue(resumed, "cloud maps did not resume after the link came back")
        print(f"link down {t_down:.1f} .. {t_clear:.1f} s: robot moved {moved:.2f} m, {len(during)} robot decisions",
              flush=True)
        check_all_alive(self, "faults_link_forced_down", self.procs, faults=1)

    def test_3_thirty_percent_extra_loss(self):
        self.addCleanup(rospy.set_param, "cloud_link/extra_loss", 0.0)     # also when a check below fails
        rospy.set_param("cloud_link/extra_loss", 0.3)
        t_set = now()
        lossy = wait_until(lambda: [m for m in self.link.since(t_set) if m.loss_probability >= 0.29], 5)
        self.assertTrue(lossy, "link_state did not show the extra loss")
        first = lossy[0]
        t0 = first.header.stamp.to_sec()
        sim_sleep(15.0)
        last = self.link.last()
        t1 = last.header.stamp.to_sec()
        rospy.set_param("cloud_link/extra_loss", 0.0)
        dropped = last.messages_dropped - first.messages_dropped
        delivered = self.cloud_scans.count(t0, t1) + self.maps.count(t0, t1)
        fraction = dropped / max(1, dropped + delivered)
        maps = self.maps.count(t0, t1)
        print(f"extra loss 0.3 over {t1 - t0:.1f} s: {delivered} delivered, {dropped} dropped "
              f"({fraction:.2f}); {maps} cloud maps", flush=True)
        self.assertGreater(dropped + delivered, 60, "too few messages offered to the link to judge")
        self.assertGreater(fraction, 0.18)
        self.assertLess(fraction, 0.45)
        self.assertGreaterEqual(maps, 3, "cloud maps stopped arriving with 30 % loss")
        check_all_alive(self, "faults_extra_loss", self.procs, faults=1)

    def test_4_goal_reached_after_the_faults(self):
        reached = wait_until(lambda: self.status.last().data.startswith(("SUCCEEDED", "FAILED", "NO_PATH")),
                             150, 240)
        self.assertTrue(reached, f"the robot did not finish: {self.status.last()}")
        self.assertTrue(self.status.last().data.startswith("SUCCEEDED"), self.status.last().data)
        print(f"goal reached {now() - self.t_goal:.1f} s after it was sent", flush=True)
        check_all_alive(self, "faults_goal_reached", self.procs)


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "faults_graph", FaultsGraph)
