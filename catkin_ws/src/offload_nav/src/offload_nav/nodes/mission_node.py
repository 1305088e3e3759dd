"""The mission: sends the world's goal to ``move_base``, waits for the result or a timeout, then prints
the one-screen report and writes it with the final map and trajectory (PNG) to ``~out_dir``.

Collects: ``ground_truth/odom`` (true path, final distance), ``collision``, ``offload_agent/decision``
(queries), ``link_state`` (bytes), ``scan_local`` and ``cloud/scan`` (scan computation), ``map``.

A navigator that dies mid-mission (its goal is LOST when the respawned ``move_base`` server reports a
status without it) gets the goal again, at most ``~max_resends`` times; ``move_base`` silent for
``~server_timeout`` sim seconds is warned about, and not back within ``~restart_wait`` ends the mission
as failed ("move_base lost"). The report's notes say what happened.
"""
from __future__ import annotations

import math
import threading

import rospy
from actionlib_msgs.msg import GoalStatus, GoalStatusArray
from move_base_msgs.msg import MoveBaseAction, MoveBaseGoal
from nav_msgs.msg import OccupancyGrid, Odometry
from rospy.numpy_msg import numpy_msg

from offload_nav.core.geometry import compose, inverse
from offload_nav.core.paths import resolve, under_ros_home
from offload_nav.msg import LinkState, OffloadDecision
from offload_nav.offload.costs import CostConfig, compute_energy, radio_energy
from offload_nav.offload.mission_report import MissionReport, save_report
from offload_nav.ros.action_client import SimpleActionClient
from offload_nav.ros.graph_counters import GraphCounters
from offload_nav.ros.startup import end_launch
from offload_nav.ros.grid_convert import grid_from_msg
from offload_nav.world import load_world

STATUS = {v: k for k, v in vars(GoalStatus).items() if isinstance(v, int) and k.isupper()}


class Mission:
    def __init__(self):
        self.world_file = rospy.get_param("~world", "dead_end.yaml")
        goal = rospy.get_param("~goal", [])
        overrides = {}
        if goal:
            if len(goal) != 2 or not all(math.isfinite(float(v)) for v in goal):
                raise ValueError(f"mission ~goal: expected [x, y] in the world frame, got {goal!r}")
            overrides["goal"] = (float(goal[0]), float(goal[1]))
        self.world = load_world(resolve(self.world_file, "worlds"), **overrides)
        self.timeout = float(rospy.get_param("~timeout", 240.0))
        # relative: under ROS_HOME, where roslaunch starts the node, also when started by rosrun
        self.out_dir = under_ros_home(rospy.get_param("~out_dir", "results/demo"))
        self.success_radius = float(rospy.get_param("~success_radius", 1.0))
        self.policy = rospy.get_param("~policy", "?")
        self.max_resends = int(rospy.get_param("~max_resends", 3))
        self.server_timeout = float(rospy.get_param("~server_timeout", 3.0))
        self.restart_wait = float(rospy.get_param("~restart_wait", 60.0))
        if self.max_resends < 0 or not (self.server_timeout > 0 and self.restart_wait > 0):
            raise ValueError(f"mission: ~max_resends ({self.max_resends}) must be >= 0, ~server_timeout "
                             f"({self.server_timeout}) and ~restart_wait ({self.restart_wait}) > 0")
        self.last_server_status = None   # sim time of the last move_base/status
        self.lock = threading.Lock()
        self.counters = GraphCounters()
        self.counters.start(-math.inf)     # everything since the node started
        self.trajectory = []           # map frame (x, y, action)
        self.action = 0
        self.counts = {"decisions": 0, "queries": 0}
        self.energy = 0.0
        self.link = None
        self.map = None
        self.costs = CostConfig()
        self.last_decision_t = None
        rospy.Subscriber("ground_truth/odom", Odometry, self.on_truth, queue_size=20)
        rospy.Subscriber("offload_agent/decision", OffloadDecision, self.on_decision, queue_size=20)
        rospy.Subscriber("link_state", LinkState, lambda m: setattr(self, "link", m), queue_size=5)
        rospy.Subscriber("map", numpy_msg(OccupancyGrid), lambda m: setattr(self, "map", m), queue_size=1)
        rospy.Subscriber("move_base/status", GoalStatusArray,
                         lambda m: setattr(self, "last_server_status", rospy.Time.now().to_sec()), queue_size=1)

    def to_map(self, x, y):
        """World -> map frame (jackal_sim puts map at the start pose)."""
        return compose(inverse(self.world.start), (x, y, 0.0))[:2]

    def on_truth(self, msg: Odometry) -> None:
        x, y = msg.pose.pose.position.x, msg.pose.pose.position.y
        with self.lock:
            mx, my = self.to_map(x, y)
            if not self.trajectory or math.hypot(mx - self.trajectory[-1][0], my - self.trajectory[-1][1]) > 0.05:
                self.trajectory.append((mx, my, self.action))

    def on_decision(self, msg: OffloadDecision) -> None:
        now = msg.header.stamp.to_sec()
        with self.lock:
            if self.last_decision_t is not None:
                self.energy += compute_energy(now - self.last_decision_t, self.action == 1, self.costs)
            self.last_decision_t = now
            self.action = msg.action
            self.counts["decisions"] += 1
            self.counts["queries"] += int(msg.action == 1)

    def run(self) -> int:
        client = SimpleActionClient("move_base", MoveBaseAction)
        rospy.loginfo("mission: waiting for move_base")
        if not client.wait_for_server(rospy.Duration(60.0)):
            rospy.logfatal("mission: no move_base action server after 60 s")
            return 1
        rospy.sleep(2.0)      # the first maps and decisions
        goal = MoveBaseGoal()
        goal.target_pose.header.frame_id = "map"
        goal.target_pose.header.stamp = rospy.Time.now()
        gx, gy = self.to_map(*self.world.goal)
        goal.target_pose.pose.position.x, goal.target_pose.pose.position.y = gx, gy
        goal.target_pose.pose.orientation.w = 1.0
        t0 = rospy.Time.now()
        rospy.loginfo("mission: goal (%.2f, %.2f) in the world = (%.2f, %.2f) in map; timeout %.0f s sim",
                      self.world.goal[0], self.world.goal[1], gx, gy, self.timeout)
        client.send_goal(goal)
        finished, state, notes = self.follow(client, goal, t0.to_sec() + self.timeout)
        elapsed = (rospy.Time.now() - t0).to_sec()
        if not finished:
            client.cancel_goal()
        seen = self.counters.snapshot()
        with self.lock:
            truth = seen["truth"] or self.world.start[:2]
            final_d = math.hypot(truth[0] - self.world.goal[0], truth[1] - self.world.goal[1])
            reached = state == GoalStatus.SUCCEEDED and final_d <= self.success_radius
            link = self.link
            up, down = (int(link.bytes_up), int(link.bytes_down)) if link is not None else (0, 0)
            c = dict(self.counts)
            energy = self.energy + radio_energy(up + down, self.costs)
            report = MissionReport(
                world=self.world.name, policy=self.policy, reached=reached,
                navigator_result=STATUS.get(state, str(state)) + ("" if finished else " (timeout)"),
                time_to_goal=elapsed if reached else math.nan, elapsed=elapsed, path_length=seen["path_length"],
                final_goal_distance=final_d, collisions=seen["collisions"], cloud_queries=c["queries"],
                decisions=c["decisions"], bytes_up=up, bytes_down=down,
                scan_computation=seen["scan_computation"], energy_j=energy,
                notes=notes)
            trajectory = list(self.trajectory)
            grid = grid_from_msg(self.map) if self.map is not None else None
        if "move_base lost" in " ".join(notes):
            report.navigator_result += " (move_base lost)"
        paths = save_report(self.out_dir, report, grid, trajectory, start=(0.0, 0.0), goal=(gx, gy))
        print("\n" + report.text())
        print("  written: " + ", ".join(str(p) for p in paths) + "\n", flush=True)
        return 0 if reached else 2

    def follow(self, client, goal, deadline: float) -> tuple[bool, int, list[str]]:
        """Waits for the goal's result until sim time ``deadline``; re-sends the goal when a restarted
        move_base lost it. Returns (finished, final GoalStatus, notes)."""
        notes, resends, silent_since = [], 0, None
        while not rospy.is_shutdown():
            now = rospy.Time.now().to_sec()
            if now >= deadline:
                return False, client.get_state(), notes
            if not client.wait_for_result(rospy.Duration(min(0.5, deadline - now))):
                last = self.last_server_status
                now = rospy.Time.now().to_sec()
                if last is not None and now - last > self.server_timeout:
                    if silent_since is None:
                        silent_since = last
                        rospy.logwarn("mission: move_base silent for %.1f s (navigator died?): the robot stops on "
                                      "the cmd_vel timeout; waiting up to %.0f s for it to come back",
                                      now - last, self.restart_wait)
                    if now - silent_since > self.restart_wait:
                        notes.append(f"move_base lost: silent since t = {silent_since:.1f} s and not back "
                                     f"within {self.restart_wait:.0f} s")
                        rospy.logerr("mission: %s", notes[-1])
                        return False, GoalStatus.LOST, notes
                elif silent_since is not None:
                    rospy.loginfo("mission: move_base is back after %.1f s", now - silent_since)
                    silent_since = None
                continue
            state = client.get_state()
            if state != GoalStatus.LOST:
                return True, state, notes
            # the goal was lost: a restarted move_base reports a status without it
            if resends >= self.max_resends:
                notes.append(f"move_base lost the goal {resends + 1} times: not re-sent again (max_resends "
                             f"{self.max_resends})")
                rospy.logerr("mission: %s", notes[-1])
                return True, state, notes
            wait = max(0.1, min(self.restart_wait, deadline - rospy.Time.now().to_sec()))
            if not client.wait_for_server(rospy.Duration(wait)):
                notes.append(f"move_base lost: the goal was lost and no server came back within {wait:.0f} s")
                rospy.logerr("mission: %s", notes[-1])
                return False, GoalStatus.LOST, notes
            resends += 1
            t = rospy.Time.now().to_sec()
            notes.append(f"navigator restarted: goal re-sent at t = {t:.1f} s ({resends} of at most "
                         f"{self.max_resends})")
            rospy.logwarn("mission: move_base lost the goal: %s", notes[-1])
            goal.target_pose.header.stamp = rospy.Time.now()
            client.send_goal(goal)
            silent_since = None
        return False, client.get_state(), notes


def main() -> None:
    rospy.init_node("mission")
    try:
        mission = Mission()
    except (ValueError, OSError) as exc:
        rospy.logfatal("mission: %s", exc)
        raise SystemExit(1)
    try:
        code = mission.run()
    except (KeyboardInterrupt, rospy.ROSInterruptException):    # Ctrl-C before the end: no report
        raise SystemExit(130)
    # done (the report says how it went): the launch stops as on Ctrl-C, not with a required node's death
    end_launch()
    rospy.signal_shutdown("mission finished")
    raise SystemExit(code)
