#!/usr/bin/env python3
"""rostest checks of two robots sharing one cloud SLAM server (launched by two_robots.test).

robot1 starts at the dead end's start (2.5, 7, facing east), robot2 inside the goal's enclosure
(14.5, 7, facing north): their 12 m scans see different walls. Each robot's cloud map must come back from the one server (/cloud_slam)
through its own link, in its own frame, and, placed in the world by that robot's world -> map tf,
lie on the world's real walls (a map computed from the other robot's scans or odometry would not).
"""
import math
import sys
import unittest
from pathlib import Path

import numpy as np
import rosnode
import rospy
import rostest
import tf2_ros
from geometry_msgs.msg import Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from std_msgs.msg import UInt64

from offload_nav.core.geometry import quat_to_yaw
from offload_nav.core.paths import resolve
from offload_nav.world import load_world
from offload_nav.world.model import footprint_contains, obstacle_extent_2d

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # test/: the helpers in test/support
from support.fault_helpers import pid_of  # noqa: E402
from support.reliability_log import record  # noqa: E402

ROBOTS = ("robot1", "robot2")
NODES = ["/cloud_slam"] + [f"/{r}/{n}" for r in ROBOTS for n in
                           ("jackal_sim", "scan_clipper_local", "scan_clipper_cloud", "robot_slam", "cloud_link",
                            "map_fusion")]
RES = 0.05


def obstacle_mask(world, res=RES, dilate_m=0.15):
    """Boolean raster of the world's obstacle footprints (cell centres), dilated by dilate_m."""
    xmin, ymin, xmax, ymax = world.bounds
    pad = 1.0
    x0, y0 = xmin - pad, ymin - pad
    w, h = int(math.ceil((xmax - xmin + 2 * pad) / res)), int(math.ceil((ymax - ymin + 2 * pad) / res))
    mask = np.zeros((h, w), dtype=bool)
    for ob in world.obstacles:
        ex0, ey0, ex1, ey1 = obstacle_extent_2d(ob)
        c0, c1 = max(0, int((ex0 - x0) / res) - 1), min(w, int((ex1 - x0) / res) + 2)
        r0, r1 = max(0, int((ey0 - y0) / res) - 1), min(h, int((ey1 - y0) / res) + 2)
        for r in range(r0, r1):
            for c in range(c0, c1):
                if not mask[r, c] and footprint_contains(ob, x0 + (c + 0.5) * res, y0 + (r + 0.5) * res):
                    mask[r, c] = True
    k = int(round(dilate_m / res))
    grown = mask.copy()
    for dr in range(-k, k + 1):
        for dc in range(-k, k + 1):
            if dr * dr + dc * dc <= k * k:
                grown |= np.roll(np.roll(mask, dr, axis=0), dc, axis=1)
    return grown, (x0, y0)


def occupied_world_xy(msg, world_to_map):
    """World coordinates of the occupied cells (>= 65) of an OccupancyGrid in a frame placed by
    world_to_map = (x, y, yaw)."""
    d = np.asarray(msg.data, dtype=np.int16).reshape(msg.info.height, msg.info.width)
    rows, cols = np.nonzero(d >= 65)
    r = msg.info.resolution
    mx = msg.info.origin.position.x + (cols + 0.5) * r
    my = msg.info.origin.position.y + (rows + 0.5) * r
    x, y, yaw = world_to_map
    c, s = math.cos(yaw), math.sin(yaw)
    return x + c * mx - s * my, y + s * mx + c * my


def on_walls_fraction(xs, ys, mask, origin):
    rows = ((ys - origin[1]) / RES).astype(int)
    cols = ((xs - origin[0]) / RES).astype(int)
    inside = (rows >= 0) & (rows < mask.shape[0]) & (cols >= 0) & (cols < mask.shape[1])
    hit = np.zeros(len(xs), dtype=bool)
    hit[inside] = mask[rows[inside], cols[inside]]
    return float(hit.mean()) if len(xs) else 0.0


def yaw_of(q):
    return quat_to_yaw(q.x, q.y, q.z, q.w)


class TwoRobotsGraph(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("two_robots_checks")
        cls.world = load_world(resolve("dead_end.yaml", "worlds"))
        cls.mask, cls.origin = obstacle_mask(cls.world)
        cls.robot_side = {r: [] for r in ROBOTS}       # maps after the link: (arrival, msg, publisher)
        cls.server_side = {r: [] for r in ROBOTS}      # maps as the server publishes them
        cls.odom, cls.truth, cls.skipped = {}, {}, {}
        for r in ROBOTS:
            rospy.Subscriber(f"/{r}/cloud_map", OccupancyGrid, cls.on_map, callback_args=(r, cls.robot_side),
                             queue_size=5)
            rospy.Subscriber(f"/{r}/cloud_slam/map", OccupancyGrid, cls.on_map,
                             callback_args=(r, cls.server_side), queue_size=5)
            rospy.Subscriber(f"/{r}/odom", Odometry, lambda m, r=r: cls.odom.__setitem__(r, m), queue_size=5)
            rospy.Subscriber(f"/{r}/ground_truth/odom", Odometry, lambda m, r=r: cls.truth.__setitem__(r, m),
                             queue_size=5)
            rospy.Subscriber(f"/{r}/cloud_slam/scans_skipped", UInt64,
                             lambda m, r=r: cls.skipped.__setitem__(r, m.data), queue_size=5)
        cls.tf = tf2_ros.Buffer()
        cls.tf_listener = tf2_ros.TransformListener(cls.tf)
        rospy.sleep(1.0)
        deadline = rospy.Time.now() + rospy.Duration(30.0)
        while rospy.Time.now() < deadline and not all(n in rosnode.get_node_names() for n in NODES):
            rospy.sleep(0.5)
        cls.pids = {n: pid_of(n) for n in NODES}
        cls.crashes = 0

    @classmethod
    def on_map(cls, msg, args):
        robot, store = args
        store[robot].append((rospy.Time.now().to_sec(), msg, msg._connection_header.get("callerid")))

    def world_to_map(self, robot):
        t = self.tf.lookup_transform("world", f"{robot}/map", rospy.Time(0), rospy.Duration(10.0))
        return t.transform.translation.x, t.transform.translation.y, yaw_of(t.transform.rotation)

    def test_1_all_nodes_up_and_robot2_follows_robot1s_clock(self):
        missing = [n for n in NODES if self.pids.get(n) is None]
        self.assertFalse(missing, f"nodes not running: {missing}")
        self.assertNotIn("/robot1/cloud_slam", rosnode.get_node_names())
        self.assertNotIn("/robot2/cloud_slam", rosnode.get_node_names())
        rospy.sleep(2.0)
        for r in ROBOTS:
            self.assertIn(r, self.odom, f"no odometry from {r}")
            m = self.odom[r]
            self.assertEqual(m.header.frame_id, f"{r}/odom")
            self.assertEqual(m.child_frame_id, f"{r}/base_link")
            lag = (rospy.Time.now() - m.header.stamp).to_sec()
            self.assertLess(abs(lag), 0.5, f"{r}'s odometry is {lag:.2f} s off /clock")
            self.tf.lookup_transform(f"{r}/odom", f"{r}/base_link", rospy.Time(0), rospy.Duration(5.0))
            self.tf.lookup_transform(f"{r}/base_link", f"{r}/laser", rospy.Time(0), rospy.Duration(5.0))
            self.tf.lookup_transform(f"{r}/map", f"{r}/odom", rospy.Time(0), rospy.Duration(5.0))

    def drive(self, seconds):
        pubs = {r: rospy.Publisher(f"/{r}/cmd_vel", Twist, queue_size=1) for r in ROBOTS}
        fwd, turn = Twist(), Twist()
        fwd.linear.x = 0.3          # robot1: east, toward the corridor's mouth (x = 5)
        turn.angular.z = 0.6        # robot2: turns in place inside the enclosure
        end = rospy.Time.now() + rospy.Duration(seconds)
        while rospy.Time.now() < end:
            pubs["robot1"].publish(fwd)
            pubs["robot2"].publish(turn)
            rospy.sleep(0.05)
        for p in pubs.values():
            p.publish(Twist())

    def test_2_both_cloud_maps_come_back_from_the_one_server(self):
        self.drive(5.0)
        deadline = rospy.Time.now() + rospy.Duration(30.0)
        while rospy.Time.now() < deadline and min(len(self.robot_side[r]) for r in ROBOTS) < 4:
            rospy.sleep(0.2)
        for r in ROBOTS:
            maps = self.robot_side[r]
            self.assertGreaterEqual(len(maps), 4, f"{r}: only {len(maps)} cloud maps came back")
            self.assertTrue(all(m.header.frame_id == f"{r}/map" for _, m, _ in maps),
                            f"{r}: frames {sorted({m.header.frame_id for _, m, _ in maps})}")
            self.assertEqual({p for _, _, p in maps}, {f"/{r}/cloud_link"}, f"{r}: cloud maps not from its link")
            server = self.server_side[r]
            self.assertGreaterEqual(len(server), 4)
            self.assertEqual({p for _, _, p in server}, {"/cloud_slam"}, f"{r}: maps not from the shared server")
            stamps = [m.header.stamp.to_sec() for _, m, _ in maps]
            self.assertGreater(stamps[-1], stamps[0], f"{r}: cloud map stamps do not advance")

    def test_3_each_cloud_map_matches_its_own_robot(self):
        latest = {r: self.robot_side[r][-1][1] for r in ROBOTS if self.robot_side[r]}
        self.assertEqual(set(latest), set(ROBOTS))
        placed = {r: self.world_to_map(r) for r in ROBOTS}
        for r in ROBOTS:   # jackal_sim puts each robot's map frame at its start pose
            start = rospy.get_param(f"/{r}/jackal_sim/start") or self.world.start
            self.assertAlmostEqual(placed[r][0], start[0], delta=0.01)
            self.assertAlmostEqual(placed[r][1], start[1], delta=0.01)
            self.assertAlmostEqual(math.remainder(placed[r][2] - start[2], 2 * math.pi), 0.0, delta=0.01)
        fractions = {}
        for r in ROBOTS:
            for frame_of in ROBOTS:
                xs, ys = occupied_world_xy(latest[r], placed[frame_of])
                fractions[(r, frame_of)] = (on_walls_fraction(xs, ys, self.mask, self.origin), len(xs))
        print("fraction of occupied cells on real walls (map, placed by):", fractions, flush=True)
        for r in ROBOTS:
            other = "robot2" if r == "robot1" else "robot1"
            own, n = fractions[(r, r)]
            self.assertGreater(n, 100, f"{r}: only {n} occupied cells in its cloud map")
            self.assertGreater(own, 0.9, f"{r}: only {own:.0%} of its cloud map's walls are real walls")
            self.assertLess(fractions[(r, other)][0], 0.6,
                            f"{r}'s map also fits {other}'s placement: the check cannot tell them apart")
            # the robot itself stands in known free space of its own cloud map
            m, t = latest[r], self.truth[r].pose.pose.position
            x0, y0, yaw0 = placed[r]
            dx, dy = t.x - x0, t.y - y0
            mx, my = math.cos(yaw0) * dx + math.sin(yaw0) * dy, -math.sin(yaw0) * dx + math.cos(yaw0) * dy
            col = int((mx - m.info.origin.position.x) / m.info.resolution)
            row = int((my - m.info.origin.position.y) / m.info.resolution)
            self.assertTrue(0 <= row < m.info.height and 0 <= col < m.info.width, f"{r} is outside its map")
            cell = m.data[row * m.info.width + col]
            self.assertTrue(0 <= cell < 50, f"{r}'s own cell in its cloud map is {cell}, not free")

    def test_4_no_node_died_and_server_reports_per_client(self):
        rospy.sleep(1.5)
        for r in ROBOTS:
            self.assertIn(r, self.skipped, f"no scans_skipped from the server for {r}")
        now = {n: pid_of(n) for n in NODES}
        changed = [n for n in NODES if now[n] != self.pids[n]]
        type(self).crashes = len(changed)
        record("two_robots_graph", runs=1, crashes=len(changed), faults=0, lost=0)
        self.assertFalse(changed, f"nodes died or were respawned: {changed}")


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "two_robots_graph", TwoRobotsGraph)
