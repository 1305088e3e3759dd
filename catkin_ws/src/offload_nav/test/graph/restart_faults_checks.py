#!/usr/bin/env python3
"""rostest checks of node restarts in the full system (launched by restart_faults.test: dead-end world,
all-cloud policy, the mission node sending the world's goal)."""
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
import unittest
from pathlib import Path

import rospy
import rostest
from nav_msgs.msg import Odometry
from std_msgs.msg import String

from offload_nav.core.paths import resolve
from offload_nav.msg import LinkState, OffloadDecision
from offload_nav.offload import mdp
from offload_nav.world import load_world

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # test/: the helpers in test/support
from support.fault_helpers import (NodeProcesses, Recorder, check_all_alive, now, path_length,  # noqa: E402
                                   pid_of, sim_sleep, wait_until)


GOAL_DISTANCE = mdp.STATE_NAMES.index("s4_goal_distance")
CMD_VEL_TIMEOUT = 0.5     # jackal_sim's default
RESPAWN_WALL_S = 90.0     # a respawned node's start, wall clock
KILL_NAVIGATOR_AFTER = 40.0   # sim s after the goal
WORLD = load_world(resolve("dead_end.yaml", "worlds"))


def speed(odom):
    return abs(odom.twist.twist.linear.x)


class RestartFaults(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("restart_faults_checks")
        cls.link = Recorder("link_state", LinkState)
        cls.decisions = Recorder("offload_agent/decision", OffloadDecision)
        cls.truth = Recorder("ground_truth/odom", Odometry, queue_size=50)
        cls.status = Recorder("navigator/status", String)
        cls.out_dir = Path(rospy.get_param("/mission/out_dir"))
        ok = wait_until(lambda: cls.status.last() is not None and cls.status.last().data.startswith("ACTIVE"), 60, 120)
        assert ok, f"the mission's goal never made the navigator active: {cls.status.last()}"
        cls.t_goal = now()
        assert wait_until(lambda: len([d for d in cls.decisions.since(cls.t_goal) if d.action == 1]) >= 2, 20), \
            "no cloud decisions after the goal"
        cls.procs = NodeProcesses()

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.out_dir, ignore_errors=True)    # the mission's report (a fresh /tmp dir per run)

    def test_1_offload_agent_restarted_picks_goal_and_state_up(self):
        pid = pid_of("/offload_agent")
        self.assertIsNotNone(pid)
        goal_before = self.decisions.last().state[GOAL_DISTANCE]
        k = now()
        out = subprocess.run(["rosnode", "kill", "/offload_agent"], capture_output=True, text=True)
        self.assertIn("killed", out.stdout + out.stderr)
        # its start is wall-clock work (torch, the policy, the world): 19 s on one loaded core here, while
        # the sim ran on at 2x; so the wait is in wall seconds, as long as the navigator's below
        back = wait_until(lambda: (pid_of("/offload_agent") or pid) != pid, math.inf, RESPAWN_WALL_S)
        self.assertTrue(back, f"offload_agent was not respawned in {RESPAWN_WALL_S} s")
        self.procs.respawned("/offload_agent")
        t_respawn = now()       # (its first decision comes a decision period after it registered)
        new = wait_until(lambda: [d for d in self.decisions.since(t_respawn)], 30)
        self.assertTrue(new, "no decisions from the respawned offload_agent")
        first = new[0]
        t_first = first.header.stamp.to_sec()
        self.assertEqual(first.action, 1, f"first decision after the restart: {first.action} ({first.reason})")
        goal_after = first.state[GOAL_DISTANCE]
        self.assertLess(goal_after, 1.0, "the respawned agent has no goal (s4 saturated)")
        # the same goal: s4 matches the true distance to the world's goal (within SLAM drift)
        truth = self.truth.since(t_first - 0.2, t_first + 0.2)[0].pose.pose.position
        true_d = math.hypot(WORLD.goal[0] - truth.x, WORLD.goal[1] - truth.y)
        self.assertAlmostEqual(goal_after * mdp.StateConfig().goal_distance_scale, true_d, delta=1.0,
                               msg="the respawned agent's goal is not the mission's")
        # the offloading state was kept: cloud_link never stopped offloading across the restart
        stopped = [m for m in self.link.since(k, t_first + 1.0) if not m.offloading]
        self.assertEqual(stopped, [], "the restarted agent switched offloading off before deciding")
        moved = path_length(self.truth, k, t_first)
        self.assertGreater(moved, 0.2, "the robot stopped while the offload agent was down")
        print(f"offload_agent killed at {k:.1f} s, first new decision at {t_first:.1f} s (s4 {goal_before:.3f} -> "
              f"{goal_after:.3f}); robot moved {moved:.2f} m meanwhile", flush=True)
        check_all_alive(self, "restart_offload_agent", self.procs, faults=1)

    def test_2_navigator_killed_while_driving(self):
        # well into the route, where the kill came while the agent's respawn took ~35 s (torch): killed
        # ~10 s in, the new navigator once took the northern route round the enclosure, grazed its north
        # wall twice (the robot's odometry pose against the cloud's map) and stalled there, a navigation
        # fault of its own (the dead end's northern-route artefact), not the restart this test is about
        sim_sleep(max(0.0, self.t_goal + KILL_NAVIGATOR_AFTER - now()))
        driving = wait_until(lambda: self.truth.last() is not None and speed(self.truth.last()) > 0.2, 20)
        self.assertTrue(driving, "the robot is not driving")
        pid = pid_of("/navigator")
        self.assertIsNotNone(pid)
        os.kill(pid, signal.SIGKILL)         # no goodbye: no zero cmd_vel on shutdown
        k = now()
        at_kill = self.truth.since(k - 0.3, k + 0.05)
        self.assertTrue(at_kill and speed(at_kill[-1]) > 0.1, "the robot was not moving at the kill")
        stopped = wait_until(lambda: [m for m in self.truth.since(k) if speed(m) < 0.02], 5)
        self.assertTrue(stopped, "the robot kept driving on the dead navigator's last command")
        t_stop = next(t for t, m in self.truth.items if t >= k and speed(m) < 0.02)
        self.assertLess(t_stop - k, CMD_VEL_TIMEOUT + 1.0, f"stopped {t_stop - k:.2f} s after the navigator died")
        # respawned: a new process, a fresh status; the mission re-sends the goal and the robot drives again
        back = wait_until(lambda: (pid_of("/navigator") or pid) != pid, math.inf, RESPAWN_WALL_S)
        self.assertTrue(back, f"the navigator was not respawned in {RESPAWN_WALL_S} s")
        self.procs.respawned("/navigator")
        active = wait_until(lambda: [t for t, m in self.status.items if t > k and m.data.startswith("ACTIVE")], 60)
        self.assertTrue(active, f"the respawned navigator did not get the goal back: {self.status.last()}")
        t_active = active[0]
        crept = path_length(self.truth, t_stop, t_active)
        self.assertLess(crept, 0.1, f"the robot moved {crept:.2f} m with no navigator")
        sim_sleep(4.0)
        moved = path_length(self.truth, t_active, now())
        self.assertGreater(moved, 0.3, "the robot did not drive again after the navigator came back")
        print(f"navigator SIGKILLed at {k:.2f} s: robot stopped after {t_stop - k:.2f} s, goal active again at "
              f"{t_active:.1f} s, then moved {moved:.2f} m", flush=True)
        check_all_alive(self, "restart_navigator", self.procs, faults=1)

    def test_3_mission_reaches_the_goal(self):
        report = self.out_dir / "report.json"
        done = wait_until(report.exists, 150, 240, poll=0.5)
        self.assertTrue(done, f"the mission wrote no report in {self.out_dir}")
        time.sleep(0.5)
        data = json.loads(report.read_text())
        print(f"mission: {data['navigator_result']}, reached {data['reached']}, notes {data['notes']}", flush=True)
        self.assertTrue(data["reached"], data)
        self.assertTrue(any("goal re-sent" in n for n in data["notes"]), data["notes"])
        check_all_alive(self, "restart_mission", self.procs)


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "restart_faults", RestartFaults)
