"""ROS wrapper of :class:`offload_nav.sim.jackal_sim.JackalSim`: params in, messages out.

Time: by default the node owns sim time, steps at ``real_time_factor`` and publishes ``/clock``. With
``publish_clock: false`` it follows ``/clock`` published by another jackal_sim (a second robot in its
own namespace, see launch/two_robots.launch): it jumps to the first clock it hears, then steps its own
simulator whenever the clock has advanced by a step (several steps if it fell behind), so every robot's
stamps are on the one sim time; ``real_time_factor`` is then the leader's business.
"""
from __future__ import annotations

import threading
import time

import rospy
import tf2_ros
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Temperature
from visualization_msgs.msg import MarkerArray

from offload_nav.core.params import ConfigError, from_mapping
from offload_nav.core.paths import resolve
from offload_nav.msg import Collision
from offload_nav.ros import convert
from offload_nav.ros.markers import world_markers
from offload_nav.ros.startup import run_node
from offload_nav.sim.jackal_sim import JackalSim, SimConfig
from offload_nav.sim.urdf import read_joints
from offload_nav.srv import ResetSim, ResetSimResponse
from offload_nav.world import load_world

LAG_RESYNC_S = 1.0  # wall seconds behind schedule after which pacing restarts instead of racing

WORLD_MARKER_PERIOD = 2.0   # sim s between copies of the (latched) world markers


class JackalSimNode:
    def __init__(self):
        self.config = from_mapping(SimConfig, convert.private_params(), f"{rospy.get_name()} ~params")
        c = self.config
        overrides = {}
        if c.start:
            if len(c.start) != 3:
                raise ConfigError(f"{rospy.get_name()} ~start: expected [x, y, yaw], got {c.start}")
            overrides["start"] = tuple(float(v) for v in c.start)
        self.world = load_world(resolve(c.world, "worlds"), **overrides)
        self.sim = JackalSim(self.world, c)
        self.lock = threading.Lock()
        p = c.frame_prefix
        self.frames = {k: p + k for k in ("odom", "base_link", "laser")}
        self.world_frame, self.map_frame = "world", p + "map"
        self.clock_pub = rospy.Publisher("/clock", Clock, queue_size=10) if c.publish_clock else None
        self.leader = threading.Condition()
        self.leader_time = None          # follow mode: the newest /clock, s
        self.leader_backwards = 0
        self.scan_pub = rospy.Publisher("scan", convert.LaserScan, queue_size=5)
        self.odom_pub = rospy.Publisher("odom", Odometry, queue_size=10)
        self.gt_pub = rospy.Publisher("ground_truth/odom", Odometry, queue_size=10)
        self.collision_pub = rospy.Publisher("collision", Collision, queue_size=10)
        self.temperature_pub = rospy.Publisher("temperature", Temperature, queue_size=2)
        self.next_temperature_t = 0.0
        self.next_markers_t = WORLD_MARKER_PERIOD
        self.marker_pub = rospy.Publisher("~world_markers", MarkerArray, queue_size=1, latch=True)
        self.tf = tf2_ros.TransformBroadcaster()
        self.static_tf = tf2_ros.StaticTransformBroadcaster()
        self.rejected_commands = 0
        rospy.Subscriber("cmd_vel", Twist, self.on_cmd_vel, queue_size=1)
        rospy.Service("~reset", ResetSim, self.on_reset)
        self.publish_static()
        self.world_marker_msg = world_markers(self.world, self.world_frame)
        self.marker_pub.publish(self.world_marker_msg)
        self.scan_rate = self.sim.effective_scan_rate
        if abs(self.scan_rate - c.scan_rate) > 1e-6 * c.scan_rate:
            rospy.logwarn("jackal_sim: scan_rate %g Hz is not update_rate %g Hz divided by a whole number: scans "
                          "come every %d steps, at %g Hz (make update_rate a multiple of scan_rate)",
                          c.scan_rate, c.update_rate, self.sim._steps_per_scan, self.scan_rate)
        if not c.publish_clock:
            rospy.Subscriber("/clock", Clock, self.on_clock, queue_size=10)
        rospy.loginfo("jackal_sim: world '%s' (%s), %d obstacles, %d beams at %.0f Hz, %s",
                      self.world.name, self.world.source, len(self.world.obstacles), c.beams, self.scan_rate,
                      "real_time_factor %g" % c.real_time_factor if c.publish_clock
                      else "following /clock (publish_clock false)")

    # --- inputs ----------------------------------------------------------------------------
    def on_cmd_vel(self, msg: Twist) -> None:
        with self.lock:
            ok = self.sim.command(msg.linear.x, msg.angular.z)
        if not ok:
            self.rejected_commands += 1
            rospy.logwarn_throttle(5.0, "jackal_sim: rejected non-finite cmd_vel (linear.x=%s, angular.z=%s); "
                                   "%d rejected so far" % (msg.linear.x, msg.angular.z, self.rejected_commands))

    def on_clock(self, msg: Clock) -> None:
        with self.leader:
            self.leader_time = msg.clock.to_sec()
            self.leader.notify()

    def on_reset(self, req) -> ResetSimResponse:
        pose = (req.pose.x, req.pose.y, req.pose.theta) if req.use_pose else None
        seed = int(req.seed) if req.use_seed else None
        if seed is not None and seed < 0:
            return ResetSimResponse(False, f"seed {seed} is negative")
        with self.lock:
            try:
                self.sim.reset(pose, seed=seed)
            except ValueError as exc:
                return ResetSimResponse(False, str(exc))
            start = self.sim.pose
        self.publish_static(start)
        rospy.loginfo("jackal_sim: reset to (%.2f, %.2f, %.2f)", *start)
        return ResetSimResponse(True, "reset to (%.3f, %.3f, %.3f)" % start)

    # --- outputs ---------------------------------------------------------------------------
    def publish_static(self, start=None) -> None:
        stamp = rospy.Time.from_sec(self.sim.time)
        p = self.config.frame_prefix
        transforms = [convert.transform(stamp, p + j.parent, p + j.child, *j.xyz,
                                        quaternion=convert.rpy_to_quaternion(*j.rpy))
                      for j in read_joints(resolve(self.config.urdf))]
        if self.config.publish_world_tf:
            sx, sy, syaw = start or self.sim.pose
            transforms.append(convert.transform(stamp, self.world_frame, self.map_frame, sx, sy, 0.0, syaw))
        self.static_tf.sendTransform(transforms)

    def odometry(self, stamp, frame, x, y, yaw, v, w) -> Odometry:
        msg = Odometry()
        msg.header.stamp = stamp
        msg.header.frame_id = frame
        msg.child_frame_id = self.frames["base_link"]
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation = convert.yaw_to_quaternion(yaw)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, w
        msg.pose.covariance[0] = msg.pose.covariance[7] = 1e-3
        msg.pose.covariance[35] = 1e-2
        msg.twist.covariance[0] = msg.twist.covariance[35] = 1e-3
        return msg

    def publish_step(self, res, odom, truth, velocity) -> None:
        stamp = rospy.Time.from_sec(res.time)
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(stamp))
        self.odom_pub.publish(self.odometry(stamp, self.frames["odom"], *odom))
        self.gt_pub.publish(self.odometry(stamp, self.world_frame, *truth, *velocity))
        self.tf.sendTransform(convert.transform(stamp, self.frames["odom"], self.frames["base_link"],
                                                odom[0], odom[1], 0.0, odom[2]))
        if res.scan is not None:
            lid = self.sim.lidar
            self.scan_pub.publish(convert.laser_scan(
                rospy.Time.from_sec(res.scan_time), self.frames["laser"], res.scan, lid.angle_min,
                lid.angle_increment, lid.range_min, lid.range_max, 1.0 / self.scan_rate))
        if res.time >= self.next_temperature_t:  # the robot's thermometer, 1 Hz
            self.next_temperature_t = res.time + 1.0
            t = Temperature()
            t.header.stamp, t.header.frame_id = stamp, self.frames["base_link"]
            t.temperature = self.world.temperature.at(truth[0], truth[1])
            self.temperature_pub.publish(t)
        if res.time >= self.next_markers_t:
            # latched, and again every few seconds: a bag of the run then holds them throughout, so a
            # replay's rviz, or one whose first copy came before any tf, still draws the world
            self.next_markers_t = res.time + WORLD_MARKER_PERIOD
            self.marker_pub.publish(self.world_marker_msg)
        if res.new_collision:
            msg = Collision()
            msg.header.stamp = stamp
            msg.header.frame_id = self.world_frame
            msg.position.x, msg.position.y, msg.position.z = res.contact_point
            msg.count = self.sim.collisions
            self.collision_pub.publish(msg)
            rospy.logwarn("jackal_sim: collision %d at (%.2f, %.2f)", msg.count, *res.contact_point[:2])

    def step_once(self) -> float:
        with self.lock:
            res = self.sim.step()
            o = self.sim.odometry
            odom = (o.x, o.y, o.yaw, o.v, o.w)
            truth, velocity = self.sim.pose, self.sim.velocity
        self.publish_step(res, odom, truth, velocity)
        return res.time

    def spin_following(self) -> None:
        """Steps to the leader's /clock: a step is due once the clock is within half a step of it."""
        half = 0.5 * self.sim.dt
        seen = None
        while not rospy.is_shutdown():
            with self.leader:
                if self.leader_time is None or self.leader_time == seen:
                    self.leader.wait(0.5)
                target = seen = self.leader_time
            if target is None:
                continue
            with self.lock:
                if self.sim.time == 0.0 and target > half:   # joined a running clock: start at its time
                    self.sim.time = target
                    rospy.loginfo("jackal_sim: following /clock from t = %.3f s", target)
                    continue
                behind = target < self.sim.time - half
            if behind:
                self.leader_backwards += 1
                rospy.logwarn_throttle(5.0, "jackal_sim: /clock (%.3f s) is behind this simulator (%.3f s): "
                                       "waiting for it (did the leading jackal_sim restart?)"
                                       % (target, self.sim.time))
                continue
            while not rospy.is_shutdown() and self.sim.time + half <= target:
                self.step_once()

    def spin(self) -> None:
        if not self.config.publish_clock:
            return self.spin_following()
        rtf = self.config.real_time_factor
        wall0, sim0 = time.monotonic(), self.sim.time
        while not rospy.is_shutdown():
            t = self.step_once()
            if rtf > 0:
                ahead = (t - sim0) / rtf - (time.monotonic() - wall0)
                if ahead > 0:
                    time.sleep(ahead)
                elif ahead < -LAG_RESYNC_S:
                    wall0, sim0 = time.monotonic(), t


def main() -> None:
    run_node("jackal_sim", JackalSimNode)
