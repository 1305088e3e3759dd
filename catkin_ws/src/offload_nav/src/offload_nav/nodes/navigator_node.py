"""ROS wrapper of :class:`offload_nav.nav.navigator.Navigator`: a move_base drop-in.

Goals come from the ``move_base`` action server (move_base_msgs/MoveBaseAction: feedback, preemption,
cancel) and from ``move_base_simple/goal`` (geometry_msgs/PoseStamped, rviz's 2D Nav Goal). As move_base
does, a simple goal becomes a goal of the action server: published on ``move_base/goal`` with a goal id
of its own, it shows on ``move_base/status``, ``feedback`` and ``result`` like a client's. The map is
``map`` (nav_msgs/OccupancyGrid, the fused map in the global frame), the pose comes from tf
(``global_frame`` -> ``robot_base_frame``), the velocity from ``odom``. Every ``1 / controller_frequency``
(sim) seconds the navigator publishes ``cmd_vel``, ``~local_plan`` and, on each replan, ``~global_plan``;
``~status`` (std_msgs/String, latched) when it changes; optionally ``~trajectories`` (the DWA's scored
trajectories as markers: the cycles whose markers a subscriber gets cost every sample, the others only
those that can win). ``~goal_marker`` (latched) marks the goal being followed in rviz.
"""
from __future__ import annotations

import dataclasses
import math
import threading
from typing import Optional

import actionlib
from actionlib.goal_id_generator import GoalIDGenerator
import numpy as np
import rospy
import tf2_ros
from geometry_msgs.msg import Point, PoseStamped, Twist
from move_base_msgs.msg import MoveBaseAction, MoveBaseActionGoal, MoveBaseFeedback, MoveBaseResult
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from rospy.numpy_msg import numpy_msg
from std_msgs.msg import ColorRGBA, String
from visualization_msgs.msg import Marker, MarkerArray

from offload_nav.core.geometry import planar_yaw
from offload_nav.core.grid import Grid
from offload_nav.core.params import ConfigError, from_mapping
from offload_nav.nav.costmap import CostmapConfig
from offload_nav.nav.dwa import DWAConfig
from offload_nav.nav.global_planner import PlannerConfig
from offload_nav.nav.navigator import GoalError, Navigator, NavigatorConfig, NavOutput, NavStatus
from offload_nav.nav.node_config import NavigatorNodeConfig
from offload_nav.nav.recovery import RecoveryConfig
from offload_nav.ros import convert
from offload_nav.ros.grid_convert import grid_from_msg
from offload_nav.ros.markers import goal_cleared, goal_markers
from offload_nav.ros.startup import run_node

CONFIGS = (NavigatorNodeConfig, NavigatorConfig, CostmapConfig, PlannerConfig, DWAConfig, RecoveryConfig)
TF_ERRORS = (tf2_ros.LookupException, tf2_ros.ConnectivityException, tf2_ros.ExtrapolationException)
MARKER_RATE = 5.0   # Hz


def split_params(params: dict, source: str) -> list:
    """One config per dataclass of CONFIGS from the flat ~params; unknown names raise ConfigError."""
    names = {cls: {f.name for f in dataclasses.fields(cls)} for cls in CONFIGS}
    known = set().union(*names.values())
    unknown = sorted(k for k in params if k not in known)
    if unknown:
        raise ConfigError(f"{source}: unknown parameter(s) {unknown}; known: {sorted(known)}")
    return [from_mapping(cls, {k: v for k, v in params.items() if k in names[cls]}, source) for cls in CONFIGS]


class GoalRejected(ValueError):
    pass


def yaw_of(q) -> float:
    """The yaw of a planar quaternion; GoalRejected for NaN, zero or tilted ones (as move_base)."""
    values = (q.x, q.y, q.z, q.w)
    if not all(math.isfinite(v) for v in values):
        raise GoalRejected(f"orientation {values} is not finite")
    norm = math.sqrt(sum(v * v for v in values))
    if norm < 1e-6:
        raise GoalRejected("orientation is a zero quaternion")
    yaw = planar_yaw(tuple(v / norm for v in values), tolerance=1e-3)
    if yaw is None:
        raise GoalRejected("orientation is not about the z axis (not a 2D goal)")
    return yaw


class NavigatorNode:
    def __init__(self):
        name = rospy.get_name()
        (self.cfg, nav_cfg, cm_cfg, pl_cfg, dwa_cfg, rec_cfg) = split_params(convert.private_params(),
                                                                            f"{name} ~params")
        self.name = name
        self.nav = Navigator(nav_cfg, cm_cfg, pl_cfg, dwa_cfg, rec_cfg)
        self.rate_hz = dwa_cfg.controller_frequency
        self.lock = threading.RLock()
        self.grid: Grid = Grid(np.zeros((0, 0), dtype=np.int8), 0.05)
        self.map_received: Optional[rospy.Time] = None
        self.velocity = (0.0, 0.0)
        self.goal: Optional[tuple] = None         # (x, y, yaw) in the global frame
        self.goal_id = ""                         # the action goal's id (simple goals get one too)
        self.last_status = None
        self.status_lock = threading.Lock()
        self.goal_time = rospy.Time(0)            # poses older than the goal are not used (a reset may precede it)
        self.was_moving = False
        self.last_markers = rospy.Time(0)
        self.dropped_maps = 0

        self.tf_buffer = tf2_ros.Buffer(cache_time=rospy.Duration(30.0))
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        self.cmd_pub = rospy.Publisher("cmd_vel", Twist, queue_size=1)
        self.global_pub = rospy.Publisher("~global_plan", Path, queue_size=1, latch=True)
        self.local_pub = rospy.Publisher("~local_plan", Path, queue_size=1)
        self.status_pub = rospy.Publisher("~status", String, queue_size=5, latch=True)
        self.goal_pub = rospy.Publisher("~current_goal", PoseStamped, queue_size=1, latch=True)
        self.goal_marker_pub = rospy.Publisher("~goal_marker", MarkerArray, queue_size=2, latch=True)
        self.marker_pub = rospy.Publisher("~trajectories", MarkerArray, queue_size=1) \
            if self.cfg.publish_markers else None
        rospy.Subscriber("map", numpy_msg(OccupancyGrid), self.on_map, queue_size=1, buff_size=2 ** 24)
        rospy.Subscriber("odom", Odometry, self.on_odom, queue_size=1)
        self.server = actionlib.SimpleActionServer("move_base", MoveBaseAction, auto_start=False)
        self.action_goal_pub = rospy.Publisher("move_base/goal", MoveBaseActionGoal, queue_size=1)
        self.goal_ids = GoalIDGenerator(name + "/move_base_simple")
        self.server.register_goal_callback(self.on_action_goal)
        self.server.register_preempt_callback(self.on_action_preempt)
        self.server.start()
        rospy.Subscriber("move_base_simple/goal", PoseStamped, self.on_simple_goal, queue_size=1)
        rospy.on_shutdown(self.stop_robot)
        self.publish_status("IDLE", "waiting for a goal")
        rospy.loginfo("%s: move_base drop-in in frame '%s' (robot '%s'), %g Hz, max_vel_x %.2f, sim_time %.2f",
                      name, self.cfg.global_frame, self.cfg.robot_base_frame, self.rate_hz, dwa_cfg.max_vel_x,
                      dwa_cfg.sim_time)

    # --- inputs ------------------------------------------------------------------------------------
    def warn(self, text: str) -> None:
        rospy.logwarn_throttle(self.cfg.warn_period, f"{self.name}: {text}")

    def on_map(self, msg: OccupancyGrid) -> None:
        if msg.header.frame_id.lstrip("/") != self.cfg.global_frame:
            self.dropped_maps += 1
            self.warn(f"ignored a map in frame '{msg.header.frame_id}' (global_frame is "
                      f"'{self.cfg.global_frame}'); {self.dropped_maps} dropped")
            return
        try:
            grid = grid_from_msg(msg)
        except ValueError as exc:
            self.dropped_maps += 1
            self.warn(f"dropped malformed map on {rospy.resolve_name('map')} ({exc}); {self.dropped_maps} dropped")
            return
        with self.lock:
            self.grid = Grid(np.array(grid.data, copy=True), grid.resolution, grid.origin_x, grid.origin_y)
            self.map_received = rospy.Time.now()

    def on_odom(self, msg: Odometry) -> None:
        v, w = msg.twist.twist.linear.x, msg.twist.twist.angular.z
        if math.isfinite(v) and math.isfinite(w):
            self.velocity = (v, w)

    def goal_in_global(self, msg: PoseStamped) -> tuple[float, float, float]:
        """(x, y, yaw) of a goal in the global frame; GoalRejected with the reason otherwise."""
        p, frame = msg.pose.position, msg.header.frame_id.lstrip("/")
        if not all(math.isfinite(v) for v in (p.x, p.y, p.z)):
            raise GoalRejected(f"position ({p.x}, {p.y}, {p.z}) is not finite")
        yaw = yaw_of(msg.pose.orientation)
        if not frame:
            raise GoalRejected("header.frame_id is empty")
        if frame == self.cfg.global_frame:
            return p.x, p.y, yaw
        try:
            t = self.tf_buffer.lookup_transform(self.cfg.global_frame, frame, rospy.Time(0), rospy.Duration(0.5))
        except TF_ERRORS as exc:
            raise GoalRejected(f"cannot transform from frame '{frame}' to '{self.cfg.global_frame}': {exc}")
        tr, q = t.transform.translation, t.transform.rotation
        try:
            tyaw = yaw_of(q)
        except GoalRejected as exc:
            raise GoalRejected(f"transform '{frame}' -> '{self.cfg.global_frame}' is not planar ({exc})")
        c, s = math.cos(tyaw), math.sin(tyaw)
        return tr.x + c * p.x - s * p.y, tr.y + s * p.x + c * p.y, tyaw + yaw

    def start_goal(self, msg: PoseStamped, goal_id: str, source: str) -> Optional[str]:
        """Starts a goal; returns the rejection reason or None."""
        try:
            gx, gy, gyaw = self.goal_in_global(msg)
        except GoalRejected as exc:
            return f"goal rejected: {exc}"
        with self.lock:
            reason = self.nav.check_goal(self.grid, gx, gy)
            if reason:
                return f"goal rejected: {reason}"
            try:
                self.nav.set_goal(gx, gy, gyaw, rospy.Time.now().to_sec(), self.grid)
            except GoalError as exc:
                return f"goal rejected: {exc}"
            self.goal, self.goal_id = (gx, gy, gyaw), goal_id
            self.goal_time = now = rospy.Time.now()
        out = PoseStamped()
        out.header.stamp, out.header.frame_id = now, self.cfg.global_frame
        out.pose.position.x, out.pose.position.y = gx, gy
        out.pose.orientation = convert.yaw_to_quaternion(gyaw)
        self.goal_pub.publish(out)
        self.goal_marker_pub.publish(goal_markers(gx, gy, gyaw, self.cfg.global_frame, now, self.cfg.goal_text_size))
        rospy.loginfo("%s: new goal (%.2f, %.2f, %.2f) in '%s' from %s", self.name, gx, gy, gyaw,
                      self.cfg.global_frame, source)
        return None

    def on_simple_goal(self, msg: PoseStamped) -> None:
        """As move_base: the goal becomes an action goal with an id of its own, published on move_base/goal
        for the action's watchers and handed to the server at once (not after the loopback through the
        topic; the server ignores the copy the topic brings back: same id)."""
        goal = MoveBaseActionGoal()
        goal.header.stamp = rospy.Time.now()
        goal.goal_id = self.goal_ids.generate_ID()
        goal.goal.target_pose = msg
        # (actionlib's locks are never taken while holding self.lock: its callbacks take them the other way)
        self.server.action_server.internal_goal_callback(goal)
        self.action_goal_pub.publish(goal)

    def on_action_goal(self) -> None:
        """A new goal (a client's or a simple goal): actionlib preempts the current one as it is accepted."""
        goal = self.server.accept_new_goal()
        if goal is None:
            return
        goal_id = self.server.current_goal.get_goal_id().id
        source = "move_base_simple/goal" if goal_id.startswith(self.goal_ids.name) else "action client"
        reason = self.start_goal(goal.target_pose, goal_id, source)
        if reason:
            self.warn(f"{reason} ({source})")
            with self.lock:
                self.clear_goal()            # the goal it replaced was preempted: nothing to follow
            self.stop_robot()
            self.publish_status("REJECTED", reason)
            self.server.set_aborted(MoveBaseResult(), reason)

    def on_action_preempt(self) -> None:
        if self.server.is_new_goal_available():
            return          # a newer goal: on_action_goal takes over (actionlib preempts this one)
        with self.lock:
            self.clear_goal()
            self.stop_robot()
        self.publish_status("IDLE", "goal cancelled")
        if self.server.is_active():
            self.server.set_preempted(MoveBaseResult(), "cancelled")

    def clear_goal(self) -> None:
        """Forgets the goal (the caller holds self.lock); its marker goes."""
        self.nav.cancel()
        if self.goal is not None:
            self.goal_marker_pub.publish(goal_cleared(self.cfg.global_frame, rospy.Time.now()))
        self.goal, self.goal_id = None, ""

    # --- control loop ------------------------------------------------------------------------------
    def robot_pose(self, not_before: Optional[rospy.Time] = None) -> Optional[tuple[float, float, float]]:
        try:
            t = self.tf_buffer.lookup_transform(self.cfg.global_frame, self.cfg.robot_base_frame, rospy.Time(0))
        except TF_ERRORS as exc:
            self.warn(f"no tf {self.cfg.global_frame} -> {self.cfg.robot_base_frame} ({exc}): robot stopped")
            return None
        age = (rospy.Time.now() - t.header.stamp).to_sec()
        if age > self.cfg.transform_tolerance:
            self.warn(f"tf {self.cfg.global_frame} -> {self.cfg.robot_base_frame} is {age:.2f} s old "
                      f"(> transform_tolerance {self.cfg.transform_tolerance:g} s): robot stopped")
            return None
        if not_before is not None and t.header.stamp < not_before:
            return "wait"          # tf from before the goal (e.g. before a simulator reset): wait for a fresh one
        tr = t.transform.translation
        return tr.x, tr.y, convert.quaternion_to_yaw(t.transform.rotation)

    def cycle(self) -> None:
        with self.lock:
            if self.goal is None:
                return
            pose = self.robot_pose(self.goal_time)
            if pose == "wait":
                return
            now = rospy.Time.now()
            stale = self.cfg.map_timeout > 0 and (self.map_received is None or
                                                  (now - self.map_received).to_sec() > self.cfg.map_timeout)
            if pose is None or stale:
                if stale:
                    self.warn(f"no map for {self.cfg.map_timeout:g} s: robot stopped")
                self.stop_robot()
                return
            # every trajectory's cost only for a cycle whose markers someone will see (the choice is the same)
            self.nav.dwa.score_all = self.markers_due(now) and self.marker_pub.get_num_connections() > 0
            out = self.nav.step(self.grid, pose, self.velocity, None, now.to_sec())
            goal_id = self.goal_id
            if out.status.terminal or out.status == NavStatus.IDLE:
                self.clear_goal()
        self.publish(out, pose, now, goal_id)
        if out.status.terminal or out.status == NavStatus.IDLE:
            self.stop_robot()
            self.finish(out, goal_id)

    def finish(self, out: NavOutput, goal_id: str) -> None:
        text = f"{out.status.value}: {out.reason}"
        rospy.loginfo("%s: goal %s", self.name, text)
        # actionlib's locks, in its order: a goal accepted meanwhile is not the one that ended
        with self.server.action_server.lock, self.server.lock:
            if self.server.is_active() and self.server.current_goal.get_goal_id().id == goal_id:
                if out.status == NavStatus.SUCCEEDED:
                    self.server.set_succeeded(MoveBaseResult(), out.reason)
                else:
                    self.server.set_aborted(MoveBaseResult(), text)

    def publish(self, out: NavOutput, pose, now: rospy.Time, goal_id: str) -> None:
        cmd = Twist()
        cmd.linear.x, cmd.angular.z = out.vx, out.wz
        self.cmd_pub.publish(cmd)
        self.was_moving = True
        frame = self.cfg.global_frame
        if out.replanned and out.plan is not None:
            self.global_pub.publish(self.path_msg(out.plan, now, frame))
        if out.local_plan is not None:
            self.local_pub.publish(self.path_msg(out.local_plan, now, frame))
        self.publish_status(out.status.value, f"{out.mode}" + (f": {out.reason}" if out.reason else ""), event=False)
        if self.server.is_active() and self.server.current_goal.get_goal_id().id == goal_id:
            fb = MoveBaseFeedback()
            fb.base_position.header.stamp, fb.base_position.header.frame_id = now, frame
            fb.base_position.pose.position.x, fb.base_position.pose.position.y = pose[0], pose[1]
            fb.base_position.pose.orientation = convert.yaw_to_quaternion(pose[2])
            self.server.publish_feedback(fb)
        if out.dwa is not None and self.markers_due(now):
            self.last_markers = now
            self.marker_pub.publish(self.trajectory_markers(out, now, frame))

    def markers_due(self, now: rospy.Time) -> bool:
        return self.marker_pub is not None and (now - self.last_markers).to_sec() >= 1.0 / MARKER_RATE

    @staticmethod
    def path_msg(points: np.ndarray, stamp, frame: str) -> Path:
        msg = Path()
        msg.header.stamp, msg.header.frame_id = stamp, frame
        pts = np.asarray(points)
        yaws = pts[:, 2] if pts.shape[1] > 2 else np.arctan2(np.gradient(pts[:, 1]), np.gradient(pts[:, 0])) \
            if len(pts) > 1 else np.zeros(len(pts))
        for (x, y), yaw in zip(pts[:, :2], yaws):
            p = PoseStamped()
            p.header = msg.header
            p.pose.position.x, p.pose.position.y = float(x), float(y)
            p.pose.orientation = convert.yaw_to_quaternion(float(yaw))
            msg.poses.append(p)
        return msg

    def trajectory_markers(self, out: NavOutput, stamp, frame: str) -> MarkerArray:
        res = out.dwa
        trajectories = res.trajectories          # rolled out on demand: once here
        n = len(res.costs)
        idx = np.unique(np.linspace(0, n - 1, min(n, self.cfg.marker_trajectories)).astype(int))
        finite = res.costs[np.isfinite(res.costs)]
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        arr = MarkerArray()
        clear = Marker()
        clear.action = Marker.DELETEALL
        arr.markers.append(clear)
        for k, i in enumerate(idx):
            m = Marker()
            m.header.stamp, m.header.frame_id = stamp, frame
            m.ns, m.id, m.type, m.action = "dwa", k, Marker.LINE_STRIP, Marker.ADD
            m.pose.orientation.w = 1.0
            m.scale.x = 0.01
            if res.valid_mask[i]:
                q = (res.costs[i] - lo) / (hi - lo) if hi > lo else 0.0
                m.color = ColorRGBA(float(q), float(1.0 - q), 0.2, 0.6)
            else:
                m.color = ColorRGBA(0.5, 0.5, 0.5, 0.3)
            m.points = [Point(float(x), float(y), 0.02) for x, y in trajectories[i, ::2, :2]]
            arr.markers.append(m)
        return arr

    def publish_status(self, status: str, text: str, event: bool = True) -> None:
        """An event (a goal rejected, cancelled) always; the control cycle's status (``event`` False)
        on change only. The topic is latched: a late subscriber still gets the current status."""
        line = f"{status} {text}".strip()
        with self.status_lock:
            if not event and line == self.last_status:
                return
            self.last_status = line
            self.status_pub.publish(String(line))

    def stop_robot(self) -> None:
        if self.was_moving:
            try:
                self.cmd_pub.publish(Twist())
            except rospy.ROSException:
                pass
            self.was_moving = False

    def spin(self) -> None:
        rate = rospy.Rate(self.rate_hz)
        while not rospy.is_shutdown():
            try:
                self.cycle()
            except Exception as exc:  # a bug must not leave the robot driving
                self.stop_robot()
                rospy.logerr("%s: control cycle failed: %s", self.name, exc)
            try:
                rate.sleep()
            except rospy.ROSTimeMovedBackwardsException:
                pass
            except rospy.ROSInterruptException:
                break
        self.stop_robot()


def main() -> None:
    run_node("navigator", NavigatorNode)
