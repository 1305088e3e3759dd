"""ROS wrapper of :class:`offload_nav.slam.grid_slam.GridSlam` (run as robot_slam and as cloud_slam).

The map frame of both instances is the odom frame's origin (the robot's start pose), so their maps
agree and map_fusion can merge them cell by cell. Odometry comes from tf (odom -> base_link at the
scan's stamp), as gmapping takes it; the laser's mount from tf (base_link -> laser).

Timing topics (std_msgs/Float64, one message each per processed scan, published together right after
the scan's pose; dropped scans publish neither):

``~update_time_ms``
    Wall time of the whole per-scan work of the scan callback, ms: scan check, odometry tf lookup
    (including any wait for the tf at the scan's stamp), conversion of the ranges to numpy, SLAM
    update and the pose publication. Not counted: the one-off SLAM construction on the first scan
    (laser mount from tf) and the map publication every ``map_update_interval``.
``~core_time_ms``
    :attr:`offload_nav.slam.grid_slam.GridSlam.last_update_ms` of the same scan: the C++ core's own wall time
    (MRPT's work). ``update_time_ms - core_time_ms`` is the node's overhead per scan.

``~trajectory`` (nav_msgs/Path, latched, with each map): every scan's pose since the last reset as the
SLAM now estimates it (for the graph method at the latest optimised keyframes, so a loop closure shows
as the whole path bending into place), thinned to MAX_PATH_POSES, built only while someone subscribes;
``~pose`` is the pose when the scan came.

Load: the scan subscriber keeps one message (queue_size 1), so a node slower than its scans skips the
older ones and always works on the newest, with no queue growing behind it. ``~scans_skipped``
(std_msgs/UInt64, latched, with each map) counts the scans that never reached the callback (gaps in
the publisher's header.seq), ``~scans_dropped`` those refused (malformed, no odometry tf).

Multi-client server (``~clients: [robot1, robot2]``): one SLAM instance per client namespace ``c``,
fed from ``c/<client_scan_topic>`` (``c/cloud/scan``, cloud_link's cloud side) with frames
``<client_frame_prefix>map`` etc. (``c/map``, ``c/odom``, ``c/base_link``), and every topic and service
above under ``c/<client_namespace>/`` (``c/cloud_slam/map``, ``c/cloud_slam/reset``, ...): what a
per-robot cloud_slam would offer, so each robot's cloud_link and reset calls work unchanged.
"""
from __future__ import annotations

import dataclasses
import os
import threading
import time

import numpy as np
import rospy
from rospy.numpy_msg import numpy_msg
import tf2_ros
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import MapMetaData, OccupancyGrid, Path
from nav_msgs.srv import GetMap, GetMapResponse
from sensor_msgs.msg import LaserScan, TimeReference
from std_msgs.msg import Float64, UInt64
from std_srvs.srv import Trigger, TriggerResponse

from offload_nav.core.geometry import compose, inverse
from offload_nav.core.grid import Grid
from offload_nav.core.map_io import save_map
from offload_nav.core.paths import ros_home, under_ros_home
from offload_nav.msg import SlamStatus
from offload_nav.core.params import ConfigError, from_mapping
from offload_nav.core.scan import ScanError, check_scan
from offload_nav.ros import convert
from offload_nav.ros.grid_convert import NumpyOccupancyGrid, grid_to_msg, metadata
from offload_nav.ros.startup import run_node, shutdown_safe
from offload_nav.slam import gmapping_params
from offload_nav.slam.grid_slam import GridSlam, MapSchedule, SlamConfig, threshold_occupancy
from offload_nav.slam.node_config import GridSlamNodeConfig


IDLE_S = 0.2
"""process_all: wall seconds without a scan after which the node counts as caught up (~progress again)."""
CLOCK_RESTART_S = 2.0
"""map -> odom: a clock stepping back further than this is a new playback (else two clocks' jitter)."""
TF_WAIT_S = 0.02
"""process_all: wall seconds of waiting for a scan's odometry tf after which it counts as caught up too."""

MAX_PATH_POSES = 2000
"""``~trajectory`` carries at most this many poses (every k-th scan's on longer runs): a whole log's
trajectory every map_update_interval stays a few hundred kB, and rviz draws it at once."""


def trajectory_to_path(rows: np.ndarray, stamp: rospy.Time, frame: str, max_poses: int = MAX_PATH_POSES) -> Path:
    """nav_msgs/Path of GridSlam.trajectory() rows (stamp, x, y, yaw): each pose stamped with its scan's
    time; thinned to every k-th row (the last row always kept) when there are more than max_poses."""
    path = Path()
    path.header.stamp, path.header.frame_id = stamp, frame
    n = len(rows)
    if n == 0:
        return path
    idx = np.arange(0, n, max(1, -(-n // max_poses)))
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    for t, x, y, yaw in rows[idx]:
        p = PoseStamped()
        p.header.stamp, p.header.frame_id = rospy.Time.from_sec(float(t)), frame
        p.pose.position.x, p.pose.position.y = float(x), float(y)
        p.pose.orientation = convert.yaw_to_quaternion(float(yaw))
        path.poses.append(p)
    return path


def split_params(params: dict, source: str) -> tuple[GridSlamNodeConfig, SlamConfig]:
    slam_keys = {f.name for f in dataclasses.fields(SlamConfig)}
    node = from_mapping(GridSlamNodeConfig, {k: v for k, v in params.items() if k not in slam_keys}, source)
    slam = from_mapping(SlamConfig, {k: v for k, v in params.items() if k in slam_keys}, source)
    return node, slam


class SeqTracker:
    """Counts scans that never reached the callback: gaps in each publisher's header.seq (rospy numbers
    every message a publisher sends). A subscriber with queue_size 1 keeps only the newest scan while
    the callback is busy, so under load the node skips scans instead of queueing them; this says how
    many. A publisher that restarts (seq going back) starts a new count."""

    def __init__(self):
        self.last = {}

    def update(self, publisher: str, seq: int) -> int:
        prev = self.last.get(publisher)
        self.last[publisher] = seq
        if prev is None or seq <= prev:
            return 0
        return seq - prev - 1


class SlamClient:
    """One robot served by the node: its SLAM instance, frames, topics and services.

    Single-robot mode: the one client reads ``scan`` and publishes in the node's private namespace.
    Multi-client mode (``~clients``): client ``c`` reads ``c/<client_scan_topic>`` and publishes under
    ``c/<client_namespace>/`` with frames prefixed by ``client_frame_prefix``.
    """

    def __init__(self, node: "GridSlamNode", client: str | None):
        c = node.config
        self.node, self.client = node, client
        if client is None:
            self.name, prefix, scan_topic, ns = node.name, "", "scan", "~"
            public = "~" if c.private_topics else ""   # map, map_metadata, dynamic_map: gmapping's names
        else:
            self.name = f"{node.name}[{client}]"
            prefix = c.client_frame_prefix.format(client=client)
            scan_topic, ns = f"{client}/{c.client_scan_topic}", f"{client}/{c.client_namespace.strip('/')}/"
            public = ns
        self.map_frame, self.odom_frame, self.base_frame = (prefix + c.map_frame, prefix + c.odom_frame,
                                                            prefix + c.base_frame)
        self.ns = ns
        self.slam = None            # built at the first scan, once the laser's mount is known from tf
        self.lock = threading.Lock()
        self.map_to_odom = (0.0, 0.0, 0.0)
        self.schedule = MapSchedule(node.config.map_update_interval)
        self.reset_stamp = None     # scans stamped before the last ~reset belong to the old map: dropped
        self.last_map_msg = None
        self.last_map_wall = -float("inf")  # time.monotonic() of the last map (~bag's wall-time limit)
        self.processed = self.dropped = self.skipped = 0
        self.reason = ""
        self.last_stamp = rospy.Time()
        self.status_sent = None     # (processed, skipped, dropped) of the last ~status
        self.status_wall = 0.0
        self.seq = SeqTracker()
        self.map_pub = rospy.Publisher(public + "map", NumpyOccupancyGrid, queue_size=1, latch=True)
        self.meta_pub = rospy.Publisher(public + "map_metadata", MapMetaData, queue_size=1, latch=True)
        self.pose_pub = rospy.Publisher(ns + "pose", PoseStamped, queue_size=5)
        self.trajectory_pub = rospy.Publisher(ns + "trajectory", Path, queue_size=1, latch=True)
        self.entropy_pub = rospy.Publisher(ns + "entropy", Float64, queue_size=5)
        self.time_pub = rospy.Publisher(ns + "update_time_ms", Float64, queue_size=5)
        self.core_time_pub = rospy.Publisher(ns + "core_time_ms", Float64, queue_size=5)
        self.skipped_pub = rospy.Publisher(ns + "scans_skipped", UInt64, queue_size=1, latch=True)
        self.dropped_pub = rospy.Publisher(ns + "scans_dropped", UInt64, queue_size=1, latch=True)
        self.status_pub = rospy.Publisher(ns + "status", SlamStatus, queue_size=1, latch=True)
        # process_all: the stamp of every scan handled, for rosbag play --rate-control-topic (it pauses
        # the log while the node is behind); a dropped scan counts too, so the log never stalls on one
        self.progress_pub = (rospy.Publisher(ns + "progress", TimeReference, queue_size=100)
                             if c.process_all else None)
        self.last_progress = None
        self.in_callback, self.idle_since = False, time.monotonic()
        self.tf_wait_since = None   # time.monotonic() while waiting for a scan's odometry tf
        rospy.Service(public + "dynamic_map", GetMap, self.on_get_map)
        rospy.Service(ns + "save_map", Trigger, self.on_save_map)
        rospy.Service(ns + "reset", Trigger, self.on_reset)
        self.scan_topic = rospy.resolve_name(scan_topic)
        self.map_topic = rospy.resolve_name(public + "map")
        # process_all: rospy's queue unbounded, every scan in order; else the newest only (a live robot).
        # ~bag: the node reads the scans itself (GridSlamNode.read_bag), none from the topic
        if not c.bag:
            rospy.Subscriber(scan_topic, numpy_msg(LaserScan), self.on_scan,
                             queue_size=None if c.process_all else 1, buff_size=2 ** 22)

    # --- helpers ---------------------------------------------------------------------------
    def build_slam(self, laser_frame: str) -> None:
        # reading a bag, every tf read so far is in the buffer: waiting would only stall each scan
        wait = 0.0 if self.node.config.bag else 5.0
        x, y, yaw, z = self.node.lookup_pose(self.base_frame, laser_frame, rospy.Time(0), wait)
        cfg = dataclasses.replace(self.node.slam_config, laser_x=x, laser_y=y, laser_z=z, laser_yaw=yaw)
        self.slam = GridSlam(cfg)
        rospy.loginfo("%s: laser '%s' at (%.3f, %.3f, %.3f) yaw %.3f in '%s'", self.name, laser_frame,
                      x, y, z, yaw, self.base_frame)

    def warn_drop(self, why: str, stamp=None) -> bool:
        """Counts, says (throttled WARN) and reports a refused scan; returns False (not mapped)."""
        self.dropped += 1
        self.reason = f"dropped: {why}"
        rospy.logwarn_throttle(5.0, "%s: dropped scan on %s: %s (%d dropped, %d processed)"
                               % (self.name, self.scan_topic, why, self.dropped, self.processed))
        self.status_on_change()
        if stamp is not None:
            self.report_progress(stamp)
        return False

    def count_skipped(self, msg) -> None:
        header = getattr(msg, "_connection_header", None) or {}
        gap = self.seq.update(header.get("callerid", ""), msg.header.seq)
        if gap:
            self.skipped += gap
            why = ("not received: gaps in header.seq although every scan is queued (the publisher or the "
                   "transport lost them)" if self.node.config.process_all else
                   "busy: the node is slower than its scans and keeps the newest (a log: ~process_all, and "
                   "pace the playback)")
            self.reason = f"skipped: {why}"
            rospy.logwarn_throttle(10.0, "%s: %d scan(s) on %s skipped so far, %d processed: %s"
                                   % (self.name, self.skipped, self.scan_topic, self.processed, why))
            self.status_on_change()

    def report_progress(self, stamp) -> None:
        if self.progress_pub is not None:
            self.last_progress = stamp
            m = TimeReference()
            m.header.stamp = m.time_ref = stamp
            m.source = self.scan_topic
            self.progress_pub.publish(m)

    def publish_status(self) -> None:
        self.status_sent = (self.processed, self.skipped, self.dropped)
        self.status_wall = time.monotonic()
        m = SlamStatus(processed=self.processed, skipped=self.skipped, dropped=self.dropped,
                       process_all=self.node.config.process_all, reason=self.reason)
        m.header.stamp, m.header.frame_id = self.last_stamp, self.map_frame
        self.status_pub.publish(m)

    def status_on_change(self) -> None:
        """~status at most once a wall second between maps, when a scan was skipped or dropped."""
        if time.monotonic() - self.status_wall >= 1.0:
            self.publish_status()

    # --- scans -----------------------------------------------------------------------------
    def on_scan(self, msg: LaserScan) -> None:
        self.in_callback = True
        try:
            self.count_skipped(msg)
            self.handle_scan(msg, self.node.config.tf_timeout)
        finally:
            self.in_callback, self.idle_since = False, time.monotonic()

    def progress_heartbeat(self) -> None:
        """process_all: the last ~progress again while the node has been idle IDLE_S wall seconds (no scan
        queued: rospy runs queued scans back to back). rosbag play's rate control pauses once the log is
        max_delay past the last ~progress and resumes only on a new one: without this a gap between two
        scans longer than max_delay (or the first scan's wait) would stall the log for good. So does waiting
        for a scan's odometry tf (rosbag may have paused just before it): the node is caught up then too."""
        now, waiting = time.monotonic(), self.tf_wait_since
        if self.progress_pub is not None and self.last_progress is not None and (
                (waiting is not None and now - waiting >= TF_WAIT_S)
                or (not self.in_callback and now - self.idle_since >= IDLE_S)):
            self.report_progress(self.last_progress)
            if not self.in_callback and now - self.idle_since >= IDLE_S:
                # idle: the scans since the last map (the log's end has no next map) and the counts
                if self.slam is not None and self.last_map_msg is not None and \
                        self.last_map_msg.header.stamp != self.last_stamp:
                    self.publish_map(self.last_stamp)
                elif self.status_sent != (self.processed, self.skipped, self.dropped):
                    self.publish_status()

    def handle_scan(self, msg: LaserScan, tf_timeout: float) -> bool:
        """Map one scan (odometry from tf at its stamp, waiting up to tf_timeout wall s); False: dropped."""
        t0 = time.perf_counter()
        c = self.node.config
        if self.reset_stamp is not None:
            if msg.header.stamp < self.reset_stamp and rospy.Time.now() >= self.reset_stamp:
                self.report_progress(msg.header.stamp)
                return False  # taken before the last reset (queued or in flight): not this map's
            self.reset_stamp = None     # the first newer scan (or time went back): all new from here
        try:
            check_scan(len(msg.ranges), len(msg.intensities), msg.angle_min, msg.angle_max,
                       msg.angle_increment, msg.range_min, msg.range_max)
        except ScanError as exc:
            return self.warn_drop(str(exc), msg.header.stamp)
        try:
            if self.slam is None:
                self.build_slam(msg.header.frame_id)
                t0 = time.perf_counter()  # the one-off construction is not per-scan work
            self.tf_wait_since = time.monotonic()
            try:
                ox, oy, oyaw, _ = self.node.lookup_pose(self.odom_frame, self.base_frame, msg.header.stamp,
                                                        tf_timeout)
            finally:
                self.tf_wait_since = None
        except (tf2_ros.LookupException, tf2_ros.ExtrapolationException, tf2_ros.ConnectivityException) as exc:
            return self.warn_drop(f"no odometry tf at the scan's stamp ({exc})", msg.header.stamp)
        odom = (ox, oy, oyaw)
        range_max = msg.range_max
        if c.max_usable_range > 0.0:
            range_max = min(range_max, c.max_usable_range)
        with self.lock:
            try:
                self.slam.process(np.asarray(msg.ranges, dtype=np.float32), msg.angle_min, msg.angle_increment,
                                  msg.range_min, range_max, odom, msg.header.stamp.to_sec(),
                                  angle_max=msg.angle_max)
            except ValueError as exc:
                return self.warn_drop(str(exc), msg.header.stamp)
            core_ms = self.slam.last_update_ms
            pose = self.slam.pose
            self.map_to_odom = compose(pose, inverse(odom))
            self.processed += 1
            self.last_stamp = msg.header.stamp
        self.publish_pose(pose, msg.header.stamp)
        self.report_progress(msg.header.stamp)
        ms = (time.perf_counter() - t0) * 1e3
        self.time_pub.publish(Float64(ms))
        self.core_time_pub.publish(Float64(core_ms))
        if c.bag and c.publish_tf:      # reading a bag: map -> odom at each scan's stamp, no timer
            self.node.tf_pub.sendTransform([self.map_to_odom_tf(msg.header.stamp)])
        if self.map_due(msg.header.stamp.to_sec()):
            self.publish_map(msg.header.stamp)
        return True

    def map_due(self, stamp: float) -> bool:
        """A map every map_update_interval of scan time; reading a bag (faster than real time, a map
        costs ms of grid building and conversion) also at most once per that interval of wall time:
        the last map comes when the bag ends."""
        interval = self.node.config.map_update_interval
        if self.node.config.bag and time.monotonic() - self.last_map_wall < interval:
            return False
        if not self.schedule.due(stamp):
            return False
        self.last_map_wall = time.monotonic()
        return True

    # --- outputs ---------------------------------------------------------------------------
    def publish_pose(self, pose, stamp) -> None:
        p = PoseStamped()
        p.header.stamp, p.header.frame_id = stamp, self.map_frame
        p.pose.position.x, p.pose.position.y = pose[0], pose[1]
        p.pose.orientation = convert.yaw_to_quaternion(pose[2])
        self.pose_pub.publish(p)

    def current_grid(self) -> tuple[Grid, float]:
        trinary = self.node.config.map_encoding == "trinary"
        with self.lock:
            entropy = self.slam.entropy
            if trinary:
                g = self.slam.grid()
            else:   # the probabilistic map in one C++ pass (what the training env takes too)
                data, res, ox, oy = self.slam.occupancy_percent()
        if trinary:
            data, res, ox, oy = (threshold_occupancy(g, self.node.config.occ_thresh).reshape(g.height, g.width),
                                 g.resolution, g.origin_x, g.origin_y)
        return Grid(data=data, resolution=res, origin_x=ox, origin_y=oy), entropy

    def publish_map(self, stamp: rospy.Time) -> None:
        grid, entropy = self.current_grid()
        if self.trajectory_pub.get_num_connections():   # a Path of 2000 poses is ms of Python per map
            with self.lock:
                rows = self.slam.trajectory()
            self.trajectory_pub.publish(trajectory_to_path(rows, stamp, self.map_frame))
        msg = grid_to_msg(grid, stamp, self.map_frame)
        self.last_map_msg = msg
        self.map_pub.publish(msg)
        self.meta_pub.publish(metadata(grid, stamp))
        self.entropy_pub.publish(Float64(entropy))
        self.skipped_pub.publish(UInt64(self.skipped))
        self.dropped_pub.publish(UInt64(self.dropped))
        if self.status_sent != (self.processed, self.skipped, self.dropped):
            self.publish_status()

    def map_to_odom_tf(self, stamp: rospy.Time):
        x, y, yaw = self.map_to_odom
        return convert.transform(stamp, self.map_frame, self.odom_frame, x, y, 0.0, yaw)

    # --- services --------------------------------------------------------------------------
    def on_get_map(self, _req) -> GetMapResponse:
        if self.last_map_msg is None:
            rospy.logwarn("%s: dynamic_map asked before the first map", self.name)
            return GetMapResponse()
        return GetMapResponse(self.last_map_msg)

    def map_stem(self) -> str:
        suffix = "" if self.client is None else "_" + self.client.replace("/", "_")
        if self.node.config.map_file:
            return str(under_ros_home(self.node.config.map_file)) + suffix
        return os.path.join(ros_home(), self.node.name.strip("/").replace("/", "_") + suffix + "_map")

    def on_save_map(self, _req) -> TriggerResponse:
        if self.slam is None:
            return TriggerResponse(False, "no map yet: no scan has been processed")
        grid, _ = self.current_grid()
        try:
            pgm, yml = save_map(grid, self.map_stem())
        except OSError as exc:
            return TriggerResponse(False, f"cannot write {self.map_stem()}: {exc}")
        rospy.loginfo("%s: map saved to %s and %s", self.name, pgm, yml)
        return TriggerResponse(True, f"{pgm} {yml}")

    def save_on_shutdown(self) -> None:
        if self.slam is not None:
            self.on_save_map(None)

    def on_reset(self, _req) -> TriggerResponse:
        with self.lock:
            if self.slam is not None:
                self.slam.reset()
            self.map_to_odom = (0.0, 0.0, 0.0)
            self.schedule.reset()
            self.reset_stamp = rospy.Time.now()
        rospy.loginfo("%s: map and pose reset", self.name)
        return TriggerResponse(True, "reset")


class GridSlamNode:
    def __init__(self):
        name = rospy.get_name()
        source = f"{name} ~params"
        given = gmapping_params.translate(convert.private_params(), source)
        for line in given.mapped:
            rospy.loginfo("%s: gmapping parameter %s", name, line)
        for line in given.ignored:
            rospy.logwarn("%s: gmapping parameter %s", name, line)
        self.config, self.slam_config = split_params(given.params, source)
        self.name = name
        # process_all: a scan may wait behind others (a log paced by the node), its odometry tf with it
        cache = 600.0 if self.config.process_all else 60.0
        self.tf_buffer = tf2_ros.Buffer(cache_time=rospy.Duration(cache))
        if self.config.bag:
            # the bag's tf goes into the buffer as it is read (its republication must not come back)
            if not os.path.isfile(self.config.bag):
                raise ConfigError(f"{name}: parameter 'bag': no file {self.config.bag!r} (give an absolute "
                                  "path: roslaunch starts nodes in ROS_HOME)")
        elif self.config.process_all:
            # a log on the topics: its clock may step back a hair (two /clock publishers), and a
            # TransformListener clears its whole buffer at every step back: the tf of the queued scans
            from tf2_msgs.msg import TFMessage
            rospy.Subscriber("/tf", TFMessage, self.on_tf, callback_args=False, queue_size=None)
            rospy.Subscriber("/tf_static", TFMessage, self.on_tf, callback_args=True, queue_size=None)
        else:
            self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        self.tf_pub = tf2_ros.TransformBroadcaster()
        names = self.config.client_names()
        self.clients = [SlamClient(self, n) for n in names] if names else [SlamClient(self, None)]
        self.last_tf_stamp = None
        if self.config.publish_tf and not self.config.bag:
            # reset: a clock that goes back (a bag played again) restarts the timer instead of ending it
            rospy.Timer(rospy.Duration(1.0 / self.config.tf_rate), shutdown_safe(self.publish_tf), reset=True)
        if self.config.process_all and not self.config.bag:
            # on the wall clock: a paused log's sim clock stands still
            threading.Thread(target=self.heartbeat, name="progress_heartbeat", daemon=True).start()
        if self.config.save_map_on_shutdown:
            rospy.on_shutdown(self.save_on_shutdown)
        tf_note = ", publishing map -> odom" if self.config.publish_tf else ""
        if names:
            rospy.loginfo("%s: %s SLAM server for %d clients (%s): scans on %s, maps on %s, map every %.1f s%s",
                          name, self.slam_config.method, len(names), ", ".join(names),
                          ", ".join(cl.scan_topic for cl in self.clients),
                          ", ".join(rospy.resolve_name(cl.ns + "map") for cl in self.clients),
                          self.config.map_update_interval, tf_note)
        else:
            rospy.loginfo("%s: %s SLAM on %s, map (%s) on %s every %.1f s%s%s", name, self.slam_config.method,
                          f"the bag {self.config.bag}" if self.config.bag else rospy.resolve_name("scan"),
                          self.config.map_encoding, self.clients[0].map_topic,
                          self.config.map_update_interval, tf_note,
                          ", every scan processed in order" if self.config.process_all else "")

    def lookup_pose(self, target: str, source: str, stamp: rospy.Time, timeout: float):
        """(x, y, yaw, z) of source in target at stamp, waiting up to ``timeout`` wall seconds for the tf.
        Polled on the wall clock: tf2_ros' own wait sleeps on a rospy.Rate, 50 ms at a time and forever
        while the sim clock stands still (a log paused until this node catches up)."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                t = self.tf_buffer.lookup_transform(target, source, stamp)
                break
            except (tf2_ros.LookupException, tf2_ros.ExtrapolationException, tf2_ros.ConnectivityException):
                if time.monotonic() >= deadline or rospy.is_shutdown():
                    raise
                time.sleep(0.0005)
        tr = t.transform.translation
        return tr.x, tr.y, convert.quaternion_to_yaw(t.transform.rotation), tr.z

    # single-robot mode: the one client's state, as before the multi-client mode (tests read these)
    @property
    def slam(self):
        return self.clients[0].slam

    @property
    def dropped(self) -> int:
        return sum(c.dropped for c in self.clients)

    def publish_tf(self, _event) -> None:
        """map -> odom at now(), once per stamp. On sim time the timer fires as often as its period
        fits into each step of /clock, all at one now(), when the clock steps slower than ``tf_rate``
        (a bag's /clock at the scan rate, a fast playback); tf2 drops a repeated stamp with a
        TF_REPEATED_DATA warning in every listener, so a stamp that has not advanced is not sent again.
        A stamp more than CLOCK_RESTART_S behind the last one is a clock that went back (a bag played
        again): sent; a smaller step back (a bag's /clock and rosbag's --clock, up to rate x 10 ms apart)
        is not, as tf2 would drop it as old or repeated data."""
        stamp = rospy.Time.now()
        last = self.last_tf_stamp
        if last is not None and stamp <= last and (last - stamp).to_sec() <= CLOCK_RESTART_S:
            return
        self.last_tf_stamp = stamp
        self.tf_pub.sendTransform([c.map_to_odom_tf(stamp) for c in self.clients])

    def on_tf(self, msg, static: bool) -> None:
        self.put_transforms(msg.transforms, static, msg._connection_header.get("callerid", "tf"))

    def put_transforms(self, transforms, static: bool, authority: str) -> None:
        for t in transforms:
            try:
                (self.tf_buffer.set_transform_static if static else self.tf_buffer.set_transform)(t, authority)
            except tf2_ros.TransformException as exc:   # tf2 refuses it (NaN, empty frame): not ours to map
                rospy.logwarn_throttle(10.0, "%s: transform %s -> %s refused: %s", self.name,
                                       t.header.frame_id, t.child_frame_id, exc)

    def heartbeat(self) -> None:
        while not rospy.is_shutdown():
            time.sleep(TF_WAIT_S)
            for c in self.clients:
                try:
                    c.progress_heartbeat()
                except rospy.ROSException:      # publish() to a topic closed by the shutdown under way
                    return

    def spin(self) -> None:
        if self.config.bag:
            self.read_bag(self.config.bag)
        rospy.spin()

    def read_bag(self, path: str) -> None:
        """Maps the bag's scans in order (~bag), at the node's own speed: every message read in turn, the
        tf into the buffer, each scan mapped once the odometry tf at its stamp has been read (a tf
        written just after its scan), or dropped when the log is ``tf_timeout`` s past it without one.
        Republishes the bag's scan, tf and tf_static (and /clock on sim time) as read, for rviz."""
        import collections
        import rosbag
        from rosgraph_msgs.msg import Clock
        from tf2_msgs.msg import TFMessage
        client = self.clients[0]
        scan_pub = rospy.Publisher(client.scan_topic, LaserScan, queue_size=100)
        tf_pubs = {"/tf": rospy.Publisher("/tf", TFMessage, queue_size=100),
                   "/tf_static": rospy.Publisher("/tf_static", TFMessage, queue_size=10, latch=True)}
        statics = TFMessage()
        clock_pub = rospy.Publisher("/clock", Clock, queue_size=10) if rospy.get_param("/use_sim_time", False) else None
        last_clock = None
        pending = collections.deque()
        wait = rospy.Duration(self.config.tf_timeout)

        def ready(scan, now) -> bool:
            stamp = scan.header.stamp
            if client.slam is None and not self.tf_buffer.can_transform(client.base_frame, scan.header.frame_id,
                                                                        rospy.Time(0)):
                return now - stamp > wait
            return self.tf_buffer.can_transform(client.odom_frame, client.base_frame, stamp) or now - stamp > wait

        def flush(now, final=False) -> None:
            while pending and (final or ready(pending[0], now)):
                client.handle_scan(pending.popleft(), 0.0)

        rospy.loginfo("%s: reading %s", self.name, path)
        t0, n_scans = time.monotonic(), 0
        try:
            with rosbag.Bag(path) as bag:
                for topic, msg, t in bag.read_messages():
                    if rospy.is_shutdown():
                        return
                    if clock_pub is not None and (last_clock is None or t > last_clock):
                        clock_pub.publish(Clock(t))
                        last_clock = t
                    if topic in tf_pubs:
                        static = topic == "/tf_static"
                        self.put_transforms(msg.transforms, static, "bag")
                        if static:  # one latched message holds every static transform read so far
                            statics.transforms.extend(msg.transforms)
                            msg = statics
                        tf_pubs[topic].publish(msg)
                    elif topic == client.scan_topic:
                        scan_pub.publish(msg)
                        pending.append(msg)
                        n_scans += 1
                    flush(t)
                flush(None, final=True)
        except (rosbag.ROSBagException, OSError) as exc:
            rospy.logerr("%s: cannot read the bag %s: %s", self.name, path, exc)
            return
        if client.slam is not None:
            client.publish_map(client.last_stamp)
        client.publish_status()
        rospy.loginfo("%s: %s read in %.1f s: %d scans, %d mapped, %d dropped; the map stays published",
                      self.name, path, time.monotonic() - t0, n_scans, client.processed, client.dropped)

    def save_on_shutdown(self) -> None:
        for c in self.clients:
            c.save_on_shutdown()


def main() -> None:
    run_node("grid_slam", GridSlamNode)
