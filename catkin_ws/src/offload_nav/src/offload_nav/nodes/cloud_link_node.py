"""ROS wrapper of :class:`offload_nav.net.cloud_link.CloudLink`: the emulated robot <-> cloud wireless link
(the training env runs the same object, so the forwarding rules below are the env's too).

While offloading, each scan on ``scan_cloud`` (robot side) is sent up and published on ``cloud/scan``
(cloud side) when it arrives, and each map on ``cloud_slam/map`` (cloud side) is sent down and
published on ``cloud_map`` (robot side, latched). With ``~force auto`` the offload agent's latched
``scan_plan`` (offload_nav/ScanPlan) says whether to offload and at which range: a scan is clipped to
the plan's cloud range when that is shorter than its own range. Both come from one message and are
applied together, so a scan never carries one decision's range and another's routing. Older clients
may publish ``offload_request`` (std_msgs/Bool: offload at the scan's full range) instead; once a
``scan_plan`` has arrived, ``offload_request`` is ignored (logged once). A scan's size on the link is
that of the clipped scan's wire format (:func:`offload_nav.core.scan_codec.scan_message_bytes`, as in
the training env); maps count their serialized size. Arrival times are sim time; header stamps are left
unchanged, so consumers compute staleness from them. The link's physics uses the robot's true
position (``ground_truth/odom``, world frame).

Cloud availability (``link_state.cloud_available``, :class:`offload_nav.net.cloud_watch.CloudWatch`): the
cloud is available while the cloud SLAM server (``~cloud_server``, default ``cloud_slam``) holds a
connection to ``cloud/scan`` and answers: a scan delivered to it stamped ``~cloud_map_interval`` or
more after its last map must be answered by a map within ``~cloud_timeout`` (an unresponsive server
is given another chance after ``~cloud_retry``).

Fault injection at run time: ``~extra_loss`` (an extra, independent loss probability) and
``~force_down`` (the link down wherever the robot is) are re-read from the parameter server every
``~fault_poll_period`` sim seconds, e.g. ``rosparam set /cloud_link/force_down true``.
"""
from __future__ import annotations

import io
import math
import threading

import numpy as np
import rospy
from nav_msgs.msg import OccupancyGrid, Odometry
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Bool

from offload_nav.core.params import ConfigError, from_mapping
from offload_nav.core.paths import resolve
from offload_nav.core.scan import clip_ranges
from offload_nav.core.scan_codec import scan_message_bytes
from offload_nav.msg import LinkState, ScanPlan
from offload_nav.net.cloud_link import CloudLink, episode_link_rng
from offload_nav.net.link_model import LinkConfig
from offload_nav.ros import convert
from offload_nav.ros.grid_convert import NumpyOccupancyGrid, cells
from offload_nav.ros.numpy_wire import NumpyLaserScan, wire_array
from offload_nav.ros.scan_plan import TOPIC as PLAN_TOPIC, plan_of
from offload_nav.ros.startup import run_node, shutdown_safe
from offload_nav.srv import ResetLink, ResetLinkRequest, ResetLinkResponse
from offload_nav.world import load_world


def serialized_size(msg) -> int:
    buf = io.BytesIO()
    msg.serialize(buf)
    return buf.tell()


def prepare_scan(msg: LaserScan, scan_range: float) -> int:
    """Makes a received scan (plain or :data:`NumpyLaserScan`) the one the link carries: clipped to
    ``scan_range`` when that is shorter than its own range, its arrays ready to publish as a
    :data:`NumpyLaserScan`. Returns its size on the link (its wire format's, as the training env counts)."""
    if scan_range < msg.range_max:
        msg.ranges, msg.range_max = clip_ranges(msg.ranges, scan_range), scan_range
    msg.ranges = wire_array(msg.ranges, np.float32)
    msg.intensities = wire_array(msg.intensities, np.float32)
    return scan_message_bytes(msg.ranges, msg.range_max)


class CloudLinkNode:
    def __init__(self):
        source = f"{rospy.get_name()} ~params"
        self.config = from_mapping(LinkConfig, convert.private_params(), source)
        c = self.config
        c.check(source)
        self.world = load_world(resolve(c.world, "worlds"))
        if self.world.network is None:
            raise ConfigError(f"{self.world.source or c.world}: the world has no 'network' section "
                              "(access_point, range): there is no link to emulate")
        self.link = CloudLink(c, self.world.network, source=self.world.source or c.world,
                              offloading=c.force == "on")
        self.model = self.link.model
        self.lock = threading.Lock()
        self.position = (float(self.world.start[0]), float(self.world.start[1]))
        self.was_up = None
        self.bad_positions = 0
        # cloud availability: the server's connection to cloud/scan and its answers
        self.cloud_server = rospy.resolve_name(c.cloud_server) if c.cloud_server else ""
        self.was_available = None
        self.reset_stamp = -math.inf    # scans and maps stamped before the last ~reset are dropped
        self.faults = (self.model.extra_loss, self.model.forced_down)
        self.cloud_range = math.inf     # the latest plan's, changed with the offloading state under the lock
        self.planned = False            # a scan_plan arrived: offload_request is ignored from then on

        # Scans and maps as arrays: a tuple of 200 000 cells costs tens of ms to deserialise, measure and
        # serialise again, a delay the link's model does not hold (the graph tests measure it against the model).
        self.cloud_scan_pub = rospy.Publisher("cloud/scan", NumpyLaserScan, queue_size=10)
        self.cloud_map_pub = rospy.Publisher("cloud_map", NumpyOccupancyGrid, queue_size=1, latch=True)
        self.state_pub = rospy.Publisher("link_state", LinkState, queue_size=10)
        rospy.Subscriber("ground_truth/odom", Odometry, self.on_odom, queue_size=10)
        rospy.Subscriber("scan_cloud", NumpyLaserScan, self.on_scan, queue_size=10, buff_size=2 ** 22)
        rospy.Subscriber("cloud_slam/map", NumpyOccupancyGrid, self.on_map, queue_size=2,
                         buff_size=2 ** 24)
        if c.force == "auto":
            rospy.Subscriber(PLAN_TOPIC, ScanPlan, self.on_plan, queue_size=10)
            rospy.Subscriber("offload_request", Bool, self.on_request, queue_size=10)
        rospy.Service("~reset", ResetLink, self.on_reset)
        self.fault_timer = rospy.Timer(rospy.Duration(c.fault_poll_period), shutdown_safe(self.poll_faults), reset=True)
        ch, net = self.model.channel, self.world.network
        mode = f"forced {c.force}" if c.force != "auto" else f"on plan ({rospy.resolve_name(PLAN_TOPIC)})"
        rospy.loginfo("%s: world '%s' (%s): access point (%.2f, %.2f), range %.1f m; B %.3g Hz, P %.3g W, "
                      "alpha %.3g, N %.3g, sigma^2 %.3g W: %.2f Mbit/s at 1 m, %.2f Mbit/s at the edge; "
                      "offloading %s; robot assumed at the world's start until %s",
                      rospy.get_name(), self.world.name, self.world.source, net.access_point[0], net.access_point[1],
                      net.range, ch.bandwidth, ch.tx_power, ch.path_loss_exponent, ch.interferers, ch.noise_power,
                      ch.capacity(1.0) / 1e6, ch.capacity(net.range) / 1e6, mode,
                      rospy.resolve_name("ground_truth/odom"))

    # --- inputs ----------------------------------------------------------------------------
    def on_odom(self, msg: Odometry) -> None:
        x, y = msg.pose.pose.position.x, msg.pose.pose.position.y
        if not (math.isfinite(x) and math.isfinite(y)):
            self.bad_positions += 1
            rospy.logwarn_throttle(self.config.warn_period,
                                   "%s: non-finite position (%s, %s) on %s ignored, keeping (%.2f, %.2f); %d so far"
                                   % (rospy.get_name(), x, y, rospy.resolve_name("ground_truth/odom"),
                                      self.position[0], self.position[1], self.bad_positions))
            return
        with self.lock:
            self.position = (x, y)
            state = self.model.state_at(x, y)
        self.log_up_down(state)

    def on_plan(self, msg: ScanPlan) -> None:
        plan = plan_of(msg, self.config.warn_period)
        if plan is not None:
            self.set_offloading(plan.offloading, PLAN_TOPIC, plan.cloud_range, from_plan=True)

    def on_request(self, msg: Bool) -> None:
        if self.planned:
            rospy.logwarn_once("%s: ignoring %s: %s carries the offload agent's decisions"
                               % (rospy.get_name(), rospy.resolve_name("offload_request"),
                                  rospy.resolve_name(PLAN_TOPIC)))
            return
        self.set_offloading(bool(msg.data), "offload_request")

    @property
    def offloading(self) -> bool:
        return self.link.offloading

    def on_scan(self, msg: LaserScan) -> None:
        now = rospy.Time.now().to_sec()
        with self.lock:     # the range and the offloading state of one plan
            if msg.header.stamp.to_sec() < self.reset_stamp <= now or not self.link.offloading:
                return      # taken before the last ~reset (the old episode's), or not offloading
            size = prepare_scan(msg, self.cloud_range)
            self.link.send_scan(msg, size, msg.header.stamp.to_sec(), now, *self.position)

    def on_map(self, msg: OccupancyGrid) -> None:
        now = rospy.Time.now().to_sec()
        msg.data = cells(msg.data)
        size = serialized_size(msg)
        with self.lock:
            if msg.header.stamp.to_sec() < self.reset_stamp <= now:
                return      # the old episode's map
            self.link.map_from_cloud(msg, size, msg.header.stamp.to_sec(), now, *self.position)

    def poll_faults(self, _event=None) -> None:
        """Re-reads the fault-injection params (~extra_loss, ~force_down); a bad value is refused with a warning."""
        try:
            extra = rospy.get_param("~extra_loss", self.config.extra_loss)
            down = rospy.get_param("~force_down", self.config.force_down)
        except (rospy.ROSException, OSError) as exc:   # master unreachable: keep the faults in effect
            rospy.logwarn_throttle(self.config.warn_period, f"{rospy.get_name()}: cannot read the fault params: {exc}")
            return
        if isinstance(extra, bool) or not isinstance(extra, (int, float)) or not 0.0 <= extra <= 1.0 \
                or not isinstance(down, bool):
            rospy.logwarn_throttle(self.config.warn_period,
                                   f"{rospy.get_name()}: ignored fault params ~extra_loss = {extra!r} (a "
                                   f"probability in [0, 1]) / ~force_down = {down!r} (a bool)")
            return
        with self.lock:
            if (float(extra), down) == self.faults:
                return
            self.model.set_faults(extra_loss=float(extra), force_down=down)
            self.faults = (float(extra), down)
        rospy.logwarn("%s: fault injection: extra loss %.2f, link %s", rospy.get_name(), extra,
                      "forced down" if down else "not forced down")
        self.publish_state()

    def cloud_status_locked(self, now: float) -> tuple[bool, str]:
        """(available, why not) of the cloud SLAM server; call with self.lock held."""
        try:    # the caller ids of the subscribers connected to cloud/scan (rospy's transports)
            subscribers = [str(conn.endpoint_id) for conn in list(self.cloud_scan_pub.impl.connections)
                           if not getattr(conn, "done", False)]
            connected = self.cloud_server in subscribers if self.cloud_server else bool(subscribers)
        except (AttributeError, TypeError):      # rospy internals changed: any subscriber counts
            connected = self.cloud_scan_pub.get_num_connections() > 0
        return self.link.cloud_status(connected, now, self.cloud_server or "no node",
                                      self.cloud_scan_pub.resolved_name)

    # --- state -----------------------------------------------------------------------------
    def set_offloading(self, on: bool, why: str, cloud_range: float = math.inf, from_plan: bool = False) -> None:
        """Offloading on or off, with the offloaded scans' range (inf: unclipped), as one change."""
        with self.lock:
            if self.config.force != "auto":
                return
            self.planned |= from_plan
            self.cloud_range = cloud_range if on else math.inf
            if not self.link.set_offloading(on, rospy.Time.now().to_sec(), *self.position):
                return
        rospy.loginfo("%s: offloading %s (%s)", rospy.get_name(), "started" if on else "stopped", why)
        self.publish_state()

    def log_up_down(self, state) -> None:
        with self.lock:
            changed, self.was_up = state.up != self.was_up, state.up
        if not changed:
            return
        if state.up:
            rospy.loginfo("%s: link up: %.1f m from the access point, %.2f Mbit/s, loss probability %.2f",
                          rospy.get_name(), state.distance, state.capacity_bps / 1e6, state.loss_probability)
        elif self.model.forced_down:
            rospy.logwarn("%s: link down: forced down (~force_down), %.1f m from the access point",
                          rospy.get_name(), state.distance)
        else:
            rospy.loginfo("%s: link down: %.1f m from the access point (range %.1f m)",
                          rospy.get_name(), state.distance, self.world.network.range)

    def publish_state(self) -> None:
        stamp = rospy.Time.now()
        with self.lock:
            state = self.model.state_at(*self.position)
            available, why = self.cloud_status_locked(stamp.to_sec())
            changed, first = available != self.was_available, self.was_available is None
            self.was_available = available
            msg = LinkState()
            msg.header.stamp = stamp
            msg.header.frame_id = "world"
            msg.up = state.up
            msg.offloading = self.offloading
            msg.cloud_available = available
            msg.distance = state.distance
            msg.distance_to_edge = state.distance_to_edge
            msg.capacity_bps = state.capacity_bps
            msg.latency_s = self.model.last_latency or 0.0
            msg.loss_probability = state.loss_probability
            msg.bytes_up = self.model.bytes_carried["up"]
            msg.bytes_down = self.model.bytes_carried["down"]
            msg.messages_dropped = self.model.messages_dropped
        self.log_up_down(state)
        if changed:
            if available:
                rospy.loginfo("%s: cloud available (%s)", rospy.get_name(), self.cloud_server or "a subscriber")
            else:    # (not yet, at start: info)
                (rospy.loginfo if first else rospy.logwarn)("%s: cloud unavailable: %s", rospy.get_name(), why)
        self.state_pub.publish(msg)

    # --- loop ------------------------------------------------------------------------------
    def deliver(self, now: float) -> None:
        with self.lock:
            scans, maps = self.link.deliver(now)
        for m in scans:
            self.cloud_scan_pub.publish(m.item)
        for m in maps:
            self.cloud_map_pub.publish(m.item)

    def empty_link(self, forget_map: bool, rng=None) -> None:
        """Drops the messages in flight, zeroes the counters and the cloud's answer tracking (and draws
        the losses from ``rng`` from now on, when given)."""
        with self.lock:
            self.link.reset(forget_map, rng)

    def restart(self) -> None:
        self.empty_link(forget_map=False)
        with self.lock:
            self.reset_stamp = -math.inf
        rospy.logwarn("%s: sim time moved backwards: link emptied and counters reset", rospy.get_name())

    def on_reset(self, req: ResetLinkRequest) -> ResetLinkResponse:
        """New episode: messages in flight are dropped, counters zeroed, the held map forgotten; with
        ``use_seed`` the losses are drawn as the training env's episode of that seed draws them."""
        self.empty_link(forget_map=True, rng=episode_link_rng(req.seed) if req.use_seed else None)
        with self.lock:
            self.reset_stamp = rospy.Time.now().to_sec()
        seeded = f", losses from episode seed {req.seed}" if req.use_seed else ""
        rospy.loginfo("%s: reset%s", rospy.get_name(), seeded)
        return ResetLinkResponse(True, "link emptied, counters zeroed" + seeded)

    def spin(self) -> None:
        rate = rospy.Rate(self.config.delivery_rate)
        period = 1.0 / self.config.state_rate
        next_state = -math.inf
        while not rospy.is_shutdown():
            now = rospy.Time.now().to_sec()
            self.deliver(now)
            if now >= next_state:
                self.publish_state()
                next_state = next_state + period if now - next_state < period else now + period
            try:
                rate.sleep()
            except rospy.exceptions.ROSTimeMovedBackwardsException:
                self.restart()
                next_state = -math.inf
            except rospy.exceptions.ROSInterruptException:
                break


def main() -> None:
    run_node("cloud_link", CloudLinkNode)
