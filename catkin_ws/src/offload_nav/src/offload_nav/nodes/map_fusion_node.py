"""ROS wrapper of :func:`offload_nav.nav.fusion.fuse`: the robot's own map plus the most recent cloud map.

Subscribes ``robot_map`` and ``cloud_map`` (nav_msgs/OccupancyGrid; remap them), publishes ``map``
(latched, the fused grid), ``map_metadata`` (latched) and ``map_features`` (offload_nav/MapFeatures) as
each input map arrives (as the training env fuses: a cloud result reaches the planner at once), and
when the held cloud map expires (checked at ``~rate``).
"""
from __future__ import annotations

import threading
from typing import Optional

import rospy
import tf2_ros
from nav_msgs.msg import MapMetaData, OccupancyGrid
from rospy.numpy_msg import numpy_msg
from std_srvs.srv import Trigger, TriggerResponse

from offload_nav.core.grid import Grid
from offload_nav.core.params import from_mapping
from offload_nav.msg import MapFeatures
from offload_nav.nav.fusion import FusionConfig, fuse
from offload_nav.offload.map_features import MapFeatureTracker
from offload_nav.ros import convert
from offload_nav.ros.grid_convert import NumpyOccupancyGrid, grid_from_msg, grid_to_msg, metadata
from offload_nav.ros.startup import run_node, shutdown_safe


class MapFusionNode:
    def __init__(self):
        self.config = from_mapping(FusionConfig, convert.private_params(), f"{rospy.get_name()} ~params")
        self.tracker = MapFeatureTracker(self.config.feature_radius)
        self.lock = threading.Lock()
        self.publish_lock = threading.Lock()   # one fused map at a time, in input order
        self.robot: Optional[tuple[Grid, rospy.Time]] = None
        self.cloud: Optional[tuple[Grid, rospy.Time]] = None
        self.cloud_stamp: Optional[rospy.Time] = None   # newest cloud map received, merged or not
        self.reset_stamp: Optional[rospy.Time] = None   # maps stamped before the last ~reset are the old episode's
        self.dirty = False
        self.dropped = {"robot_map": 0, "cloud_map": 0}

        self.tf_buffer = tf2_ros.Buffer()
        self.had_tf = False     # a tf missing at start-up (robot_slam not up yet) is warned of only
        self.tf_wait_start = None   # when it stays missing for warn_period
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        self.map_pub = rospy.Publisher("map", NumpyOccupancyGrid, queue_size=1, latch=True)
        self.meta_pub = rospy.Publisher("map_metadata", MapMetaData, queue_size=1, latch=True)
        self.features_pub = rospy.Publisher("map_features", MapFeatures, queue_size=5)
        rospy.Subscriber("robot_map", numpy_msg(OccupancyGrid), self.on_map, callback_args="robot_map",
                         queue_size=1)
        rospy.Subscriber("cloud_map", numpy_msg(OccupancyGrid), self.on_map, callback_args="cloud_map",
                         queue_size=1)
        rospy.Service("~reset", Trigger, self.on_reset)
        self.timer = rospy.Timer(rospy.Duration(1.0 / self.config.rate), shutdown_safe(self.on_timer))
        rospy.loginfo("%s: fusing %s and %s into %s at %.1f Hz (cloud maps older than %.0f s not merged)",
                      rospy.get_name(), rospy.resolve_name("robot_map"), rospy.resolve_name("cloud_map"),
                      rospy.resolve_name("map"), self.config.rate, self.config.max_cloud_age)

    # --- inputs ------------------------------------------------------------------------------------
    def on_map(self, msg: OccupancyGrid, topic: str) -> None:
        try:
            grid = grid_from_msg(msg)
        except ValueError as exc:
            self.dropped[topic] += 1
            rospy.logwarn_throttle(self.config.warn_period, "%s: dropped malformed map on %s (%s); %d dropped"
                                   % (rospy.get_name(), rospy.resolve_name(topic), exc, self.dropped[topic]))
            return
        with self.lock:
            self.hold(grid, msg.header.stamp, topic)
        self.publish_if_dirty()

    def hold(self, grid: Grid, stamp: rospy.Time, topic: str) -> None:
        """Keeps an input map for the next fusion (call with self.lock held)."""
        if self.reset_stamp is not None:
            if stamp < self.reset_stamp and rospy.Time.now() >= self.reset_stamp:
                return      # published before the last reset: the old episode's map
            if topic == "robot_map":
                self.reset_stamp = None     # robot maps come in order: the rest are new
        if topic == "robot_map":
            self.robot = (grid, stamp)
            self.dirty = True
            return
        if self.cloud_stamp is not None and stamp < self.cloud_stamp:
            rospy.logdebug("%s: ignored a cloud map older than the last one", rospy.get_name())
            return
        self.cloud_stamp = stamp
        age = (rospy.Time.now() - stamp).to_sec()
        if age > self.config.max_cloud_age:
            rospy.loginfo("%s: cloud map on %s is %.1f s old (> max_cloud_age %.1f s): not merged",
                          rospy.get_name(), rospy.resolve_name(topic), age, self.config.max_cloud_age)
            if self.cloud is not None:
                self.cloud = None
                self.dirty = True
            return
        self.cloud = (grid, stamp)
        self.dirty = True

    def on_reset(self, _req) -> TriggerResponse:
        """New episode: forgets both maps and the feature tracker until new maps arrive."""
        with self.lock:
            self.robot = self.cloud = self.cloud_stamp = None
            self.dirty = False
            self.reset_stamp = rospy.Time.now()
            self.tracker.reset()
        rospy.loginfo("%s: reset", rospy.get_name())
        return TriggerResponse(True, "maps forgotten")

    # --- output ------------------------------------------------------------------------------------
    def on_timer(self, _event) -> None:
        now = rospy.Time.now()
        with self.lock:
            if self.cloud is not None and (now - self.cloud[1]).to_sec() > self.config.max_cloud_age:
                rospy.loginfo("%s: the cloud map is now %.1f s old (> max_cloud_age %.1f s): no longer merged",
                              rospy.get_name(), (now - self.cloud[1]).to_sec(), self.config.max_cloud_age)
                self.cloud = None
                self.dirty = True
        self.publish_if_dirty()

    def publish_if_dirty(self) -> None:
        """Fuses and publishes the held maps if either changed since the last fused map."""
        with self.publish_lock:
            now = rospy.Time.now()
            with self.lock:
                if not self.dirty or self.robot is None:
                    return
                robot, cloud, cloud_stamp = self.robot, self.cloud, self.cloud_stamp
                self.dirty = False
            fused = fuse(robot[0], cloud[0] if cloud is not None else None)
            stamp = max(robot[1], cloud[1]) if cloud is not None else robot[1]
            frame = self.config.map_frame
            self.map_pub.publish(grid_to_msg(fused, stamp, frame))
            self.meta_pub.publish(metadata(fused, stamp))
            self.publish_features(fused, stamp, now, cloud_stamp)

    def publish_features(self, fused: Grid, stamp: rospy.Time, now: rospy.Time,
                         cloud_stamp: Optional[rospy.Time]) -> None:
        try:
            t = self.tf_buffer.lookup_transform(self.config.map_frame, self.config.base_frame, rospy.Time(0))
        except (tf2_ros.LookupException, tf2_ros.ConnectivityException, tf2_ros.ExtrapolationException) as exc:
            if self.tf_wait_start is None:
                self.tf_wait_start = now
            late = self.had_tf or (now - self.tf_wait_start).to_sec() >= self.config.warn_period
            log = rospy.logwarn_throttle if late else rospy.logdebug_throttle
            log(self.config.warn_period, "%s: no tf %s -> %s (%s): map_features not published"
                % (rospy.get_name(), self.config.map_frame, self.config.base_frame, exc))
            return
        self.had_tf = True
        p = t.transform.translation
        f = self.tracker.update(fused, p.x, p.y, now.to_sec(),
                                cloud_stamp.to_sec() if cloud_stamp is not None else None)
        msg = MapFeatures()
        msg.header.stamp = stamp
        msg.header.frame_id = self.config.map_frame
        msg.known_fraction_near = f.known_fraction_near
        msg.information_gain = f.information_gain
        msg.newly_known_cells = f.newly_known_cells
        msg.cloud_map_age = f.cloud_map_age
        msg.radius = f.radius
        self.features_pub.publish(msg)


def main() -> None:
    run_node("map_fusion", MapFusionNode)
