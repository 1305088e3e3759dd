"""The offloading state from live topics: what the offload agent node and NavigationEnvROS observe.

Collects the raw quantities of :class:`offload_nav.offload.mdp.StateInputs` from the running graph and hands
them to the same :func:`offload_nav.offload.mdp.build_state` the training env uses.

| input | source |
|---|---|
| front range, scan range | ``scan_local`` (robot step) or ``scan_cloud`` (cloud step), within the step's range: the scan processed |
| speed | ``odom`` twist |
| temperature | ``temperature`` (sensor_msgs/Temperature); the optimum is ``optimal_temperature`` |
| goal distance, angle | the goal of ``navigator/current_goal`` (latched), ``move_base/goal`` or ``move_base_simple/goal``; robot pose from tf |
| distance to the network edge, range | ``link_state`` (offload_nav/LinkState) |
| known fraction near, information gain, cloud staleness | ``map_features`` (offload_nav/MapFeatures) |

:meth:`LiveState.cloud_blocked` says why a cloud query cannot succeed now (link down, no live cloud SLAM
server, or ``link_state`` gone silent), for the offload agent to take the robot action instead.
"""
from __future__ import annotations

import math
import threading
from typing import Optional

import numpy as np
import rospy
import tf2_ros
from geometry_msgs.msg import PoseStamped
from move_base_msgs.msg import MoveBaseActionGoal
from nav_msgs.msg import Odometry
from sensor_msgs.msg import LaserScan, Temperature

from offload_nav.core.scan import front_clearance
from offload_nav.msg import LinkState, MapFeatures
from offload_nav.offload import mdp
from offload_nav.offload.actions import ScanPlan
from offload_nav.ros import convert


class LiveState:
    def __init__(self, state_config: mdp.StateConfig, optimal_temperature: float = 25.0,
                 map_frame: str = "map", base_frame: str = "base_link", warn_period: float = 5.0):
        self.config = state_config
        self.optimal_temperature = optimal_temperature
        self.map_frame, self.base_frame = map_frame, base_frame
        self.warn_period = warn_period
        self.lock = threading.Lock()
        self.front = {"robot": math.inf, "cloud": math.inf}
        self.scan_range = {"robot": 1.2, "cloud": 12.0}
        self.true_front_range = math.inf      # from the full-range scan: the oracle's privilege
        self.speed = 0.0
        self.temperature: Optional[float] = None
        self.goal: Optional[tuple[float, float]] = None
        self.link: Optional[LinkState] = None
        self.known_fraction_near = 0.0
        self.gain_m2 = 0.0                    # accumulated since the last take_state()
        self.cloud_stamp: Optional[float] = None
        self.collisions = 0
        self.episode_start = -math.inf        # link_state and map_features stamped earlier are ignored
        self.features_seen = False            # a map_features since the episode's start
        self.tf_buffer = tf2_ros.Buffer(cache_time=rospy.Duration(10.0))
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        rospy.Subscriber("scan_local", LaserScan, self.on_scan, callback_args="robot", queue_size=1)
        rospy.Subscriber("scan_cloud", LaserScan, self.on_scan, callback_args="cloud", queue_size=1)
        rospy.Subscriber("odom", Odometry, self.on_odom, queue_size=1)
        rospy.Subscriber("temperature", Temperature, self.on_temperature, queue_size=1)
        rospy.Subscriber("move_base/goal", MoveBaseActionGoal, self.on_action_goal, queue_size=1)
        rospy.Subscriber("move_base_simple/goal", PoseStamped, self.on_goal, queue_size=1)
        # latched by the navigator: a node started after the goal was sent still gets it
        rospy.Subscriber("navigator/current_goal", PoseStamped, self.on_goal, queue_size=1)
        rospy.Subscriber("link_state", LinkState, self.on_link, queue_size=1)
        self.link_received: Optional[float] = None   # sim time the last link_state arrived
        rospy.Subscriber("map_features", MapFeatures, self.on_features, queue_size=10)

    # --- callbacks ---------------------------------------------------------------------------
    def on_scan(self, msg: LaserScan, which: str) -> None:
        n = len(msg.ranges)
        if n < 2 or not (math.isfinite(msg.angle_min) and math.isfinite(msg.angle_increment)):
            rospy.logwarn_throttle(self.warn_period, f"offload state: malformed scan on {which} scan ignored")
            return
        ranges = np.asarray(msg.ranges, dtype=np.float32)
        angles = msg.angle_min + msg.angle_increment * np.arange(n)
        front = front_clearance(ranges, angles, math.radians(self.config.front_half_angle_deg))
        with self.lock:
            self.front[which] = front
            self.scan_range[which] = float(msg.range_max)
            if which == "cloud":
                self.true_front_range = front

    def on_odom(self, msg: Odometry) -> None:
        v = msg.twist.twist.linear.x
        if math.isfinite(v):
            self.speed = v

    def on_temperature(self, msg: Temperature) -> None:
        if math.isfinite(msg.temperature):
            self.temperature = msg.temperature

    def on_goal(self, msg: PoseStamped) -> None:
        x, y = msg.pose.position.x, msg.pose.position.y
        if not (math.isfinite(x) and math.isfinite(y)):
            rospy.logwarn_throttle(self.warn_period, "offload state: non-finite goal ignored")
            return
        if msg.header.frame_id.lstrip("/") not in ("", self.map_frame):
            try:
                t = self.tf_buffer.lookup_transform(self.map_frame, msg.header.frame_id, rospy.Time(0),
                                                    rospy.Duration(0.5))
            except (tf2_ros.LookupException, tf2_ros.ExtrapolationException, tf2_ros.ConnectivityException):
                rospy.logwarn_throttle(self.warn_period, f"offload state: goal in unknown frame "
                                       f"'{msg.header.frame_id}' ignored")
                return
            tr, yaw = t.transform.translation, convert.quaternion_to_yaw(t.transform.rotation)
            x, y = tr.x + math.cos(yaw) * x - math.sin(yaw) * y, tr.y + math.sin(yaw) * x + math.cos(yaw) * y
        self.goal = (x, y)

    def on_action_goal(self, msg: MoveBaseActionGoal) -> None:
        self.on_goal(msg.goal.target_pose)

    def on_link(self, msg: LinkState) -> None:
        if msg.header.stamp.to_sec() < self.episode_start:
            return          # the previous episode's (the robot was elsewhere)
        self.link = msg
        self.link_received = rospy.Time.now().to_sec()

    def on_features(self, msg: MapFeatures) -> None:
        if msg.header.stamp.to_sec() < self.episode_start:
            return          # of the previous episode's maps
        with self.lock:
            self.features_seen = True
            self.known_fraction_near = msg.known_fraction_near
            if math.isfinite(msg.information_gain):
                self.gain_m2 += max(0.0, msg.information_gain)
            # inf: map_fusion holds no cloud map (none since its reset): nothing is stale, nothing known
            self.cloud_stamp = msg.header.stamp.to_sec() - msg.cloud_map_age \
                if math.isfinite(msg.cloud_map_age) else None

    def new_episode(self, start: float = -math.inf) -> None:
        """Forgets the previous episode's goal, cloud map, gains and link state: the graph was reset at sim
        time ``start``, and link_state and map_features stamped before it (in flight, or published before
        the nodes' resets) are ignored, and so is a pose older than it, so the first state is not the
        previous episode's end."""
        with self.lock:
            self.goal, self.cloud_stamp = None, None
            self.gain_m2, self.known_fraction_near = 0.0, 0.0
            self.episode_start, self.features_seen = start, False
            self.link = self.link_received = None

    def discard_gain(self) -> None:
        """Zeroes the information gain accumulated for the next state."""
        with self.lock:
            self.gain_m2 = 0.0

    # --- the state ---------------------------------------------------------------------------
    def robot_pose(self) -> Optional[tuple[float, float, float]]:
        try:
            t = self.tf_buffer.lookup_transform(self.map_frame, self.base_frame, rospy.Time(0))
        except (tf2_ros.LookupException, tf2_ros.ExtrapolationException, tf2_ros.ConnectivityException):
            return None
        if t.header.stamp.to_sec() < self.episode_start:
            return None     # where the robot was before the reset
        tr = t.transform.translation
        return tr.x, tr.y, convert.quaternion_to_yaw(t.transform.rotation)

    def cloud_blocked(self, now: float, link_timeout: float) -> str:
        """Why a cloud query cannot succeed at sim time ``now`` ("" when it can): no link_state yet or none
        for ``link_timeout`` s ("link down: ..."), the link down ("link down: ..."), or cloud_link reporting
        no live cloud SLAM server ("cloud unavailable: ...")."""
        link, received = self.link, self.link_received
        if link is None or received is None:
            return "link down: no link_state received yet"
        age = now - received
        if age > link_timeout:
            return f"link down: no link_state for {age:.1f} s (cloud_link silent?)"
        if not link.up:
            if link.distance_to_edge < 0.0:
                return f"link down: {-link.distance_to_edge:.1f} m beyond the access point's range"
            return "link down: within range, but cloud_link reports the link down (a link fault)"
        if not link.cloud_available:
            return "cloud unavailable: cloud_link sees no live cloud SLAM server"
        return ""

    def missing(self) -> list[str]:
        """Inputs not received yet (the state cannot be built without them)."""
        out = []
        if self.goal is None:
            out.append("a goal (move_base/goal or move_base_simple/goal)")
        if self.link is None:
            out.append("link_state")
        if self.robot_pose() is None:
            out.append(f"tf {self.map_frame} -> {self.base_frame}")
        return out

    def take_state(self, last_plan: ScanPlan, now: float) -> tuple[np.ndarray, dict]:
        """The state for the decision at ``now`` after the step of ``last_plan`` (its scan range: the
        clippers' output may be longer, as cloud_link clips what it sends); resets the gain accumulator."""
        pose = self.robot_pose()
        which = "cloud" if last_plan.offloading else "robot"
        with self.lock:
            gain, self.gain_m2 = self.gain_m2, 0.0
            front, scan_range = self.front[which], min(self.scan_range[which], last_plan.scan_range)
            known, stamp, true_front = self.known_fraction_near, self.cloud_stamp, self.true_front_range
        link = self.link
        network_range = link.distance + link.distance_to_edge
        gx, gy = self.goal
        temperature = self.temperature if self.temperature is not None else self.optimal_temperature
        inputs = mdp.StateInputs(
            front_range=front, scan_range=scan_range, speed=self.speed, temperature=temperature,
            optimal_temperature=self.optimal_temperature,
            goal_distance=math.hypot(gx - pose[0], gy - pose[1]),
            goal_angle=math.atan2(gy - pose[1], gx - pose[0]) - pose[2],
            distance_to_edge=link.distance_to_edge, network_range=network_range,
            known_fraction_near=known, information_gain_m2=gain,
            cloud_staleness=math.inf if stamp is None else now - stamp)
        state = mdp.build_state(inputs, self.config)
        info = {"true_front_range": true_front, "pose": pose, "link_up": link.up,
                "cloud_available": link.cloud_available, "inputs": inputs}
        return state, info
