#!/usr/bin/env python3
"""rostest checks of slam_log.launch on a real log (fr079) (started by slam_log.test; see there).

The bag is written in setUpClass into a temp dir (the conversion is the log2bag command's own functions)
and mapped once by slam_log.launch at its defaults (started here with roslaunch on the test's master, as a
user starts it); the tests then judge what was received. The SLAM pose is
scored with the benchmark's relations (Kuemmerle et al. 2009) that lie inside the slice, against the raw
odometry of the same scans; the figures go to bench/results/slam_log_fr079.txt."""
import collections
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest
from pathlib import Path

import numpy as np
import rospy
import rostest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid
from nav_msgs.msg import Path as PathMsg
from rosgraph_msgs.msg import Clock
from std_msgs.msg import UInt64

from offload_nav.msg import SlamStatus
from tf2_msgs.msg import TFMessage

from offload_nav.cli.log2bag import write_bag
from offload_nav.ros import convert
from offload_nav.slam.log_convert import plan_log
from offload_nav.slam.metric import read_relations, score

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # test/: the helpers in test/support
from support.datasets import slam_datasets  # noqa: E402


PKG = Path(__file__).resolve().parents[2]
RESULTS = PKG.parents[2] / "bench" / "results"
# fr079: its wheel odometry drifts (4.5 cm and 1.1 deg per relation over these scans), so the SLAM's
# gain shows on a short slice; ACES' odometry is at the relations' own noise over its first minutes.
DATASET, SCANS = "fr079", 600
NODE = "/robot_slam"
MAP_LIMIT = 150.0           # wall seconds for the whole log (the node's speed)


class SlamLog(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("slam_log_checks")
        cls.data = slam_datasets()
        cls.tmp = Path(tempfile.mkdtemp(prefix="slam_log_"))
        cls.plan = plan_log(cls.data / DATASET / f"{DATASET}.clf.bz2", max_scans=SCANS)
        bag = cls.tmp / f"{DATASET}.bag"
        write_bag(cls.plan, str(bag))
        cls.poses, cls.maps, cls.counters, cls.status = {}, [], {}, []
        cls.tf_stamps, cls.clock_back = collections.Counter(), []
        cls.last_clock = None
        rospy.Subscriber(NODE + "/pose", PoseStamped, cls.on_pose, queue_size=5000)
        rospy.Subscriber(NODE + "/map", OccupancyGrid, cls.maps.append, queue_size=100)
        cls.paths = []
        rospy.Subscriber(NODE + "/trajectory", PathMsg, cls.paths.append, queue_size=100)
        for name in ("scans_dropped", "scans_skipped"):
            rospy.Subscriber(f"{NODE}/{name}", UInt64, lambda m, n=name: cls.counters.__setitem__(n, m.data),
                             queue_size=100)
        rospy.Subscriber("/tf", TFMessage, cls.on_tf, queue_size=5000)
        rospy.Subscriber("/clock", Clock, cls.on_clock, queue_size=5000)
        rospy.Subscriber(NODE + "/status", SlamStatus, cls.status.append, queue_size=100)
        cls.launch_log = open(cls.tmp / "launch.log", "w")
        # ~playback (slam_log_rosbag.test): the launch's playback arg; unset: its default
        cls.playback = rospy.get_param("~playback", "")
        args = [f"bag:={bag}", "method:=graph"] + ([f"playback:={cls.playback}"] if cls.playback else [])
        cls.launch = subprocess.Popen(["roslaunch", "offload_nav", "slam_log.launch"] + args,
                                      stdout=cls.launch_log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + MAP_LIMIT
        while time.monotonic() < deadline and not cls.whole_log_counted() and cls.launch.poll() is None:
            time.sleep(0.2)
        time.sleep(1.0)          # the last outputs arrive

    @classmethod
    def whole_log_counted(cls) -> bool:
        if not cls.status:
            return False
        s = cls.status[-1]
        return s.processed + s.skipped + s.dropped >= len(cls.plan.scans)

    @classmethod
    def tearDownClass(cls):
        if cls.launch.poll() is None:
            cls.launch.send_signal(signal.SIGINT)     # roslaunch's own shutdown of its nodes
            try:
                cls.launch.wait(timeout=20)
            except subprocess.TimeoutExpired:
                cls.launch.kill()
                cls.launch.wait(timeout=10)
        cls.launch_log.close()
        shutil.rmtree(cls.tmp, ignore_errors=True)

    @classmethod
    def on_pose(cls, msg):
        p = msg.pose
        cls.poses[msg.header.stamp.to_sec()] = (p.position.x, p.position.y,
                                                convert.quaternion_to_yaw(p.orientation))

    @classmethod
    def on_tf(cls, msg):
        for t in msg.transforms:
            if t.header.frame_id == "map" and t.child_frame_id == "odom":
                cls.tf_stamps[t.header.stamp.to_nsec()] += 1

    @classmethod
    def on_clock(cls, msg):
        if cls.last_clock is not None and msg.clock < cls.last_clock:
            cls.clock_back.append((cls.last_clock.to_sec(), msg.clock.to_sec()))
        cls.last_clock = msg.clock

    def test_0_the_whole_log_mapped_and_the_node_still_up(self):
        self.assertTrue(self.whole_log_counted(), f"status {self.status[-1:]} after {MAP_LIMIT:.0f} s; launch: "
                        + (self.tmp / "launch.log").read_text()[-2000:])
        self.assertIsNone(self.launch.poll(), "slam_log.launch ended with the log (its map should stay up)")
        self.assertEqual(self.status[-1].processed, len(self.plan.scans))

    def test_1_map_published_with_known_cells(self):
        self.assertTrue(self.maps, "no map on " + NODE + "/map")
        last = self.maps[-1]
        self.assertEqual(last.header.frame_id, "map")
        self.assertEqual(len(last.data), last.info.width * last.info.height)
        known = int(np.count_nonzero(np.asarray(last.data, dtype=np.int8) >= 0))
        # fr079's first 129 s: corridor and rooms seen by a 360-beam laser; tens of m^2 at least
        self.assertGreater(known * last.info.resolution ** 2, 50.0, f"{known} known cells")
        # maps come at most every map_update_interval (1 s) of scan time, up to the end of the log
        self.assertGreaterEqual(last.header.stamp.to_sec(), self.plan.end - 1.5)

    def test_2_no_scan_dropped_and_every_scan_accounted_for(self):
        self.assertIn("scans_dropped", self.counters, "no scans_dropped count received")
        self.assertEqual(self.counters["scans_dropped"], 0)
        self.assertEqual(self.counters["scans_skipped"], 0, "the paced playback lost scans")
        scan_stamps = {s.stamp for s in self.plan.scans}
        unknown = [t for t in self.poses if min(abs(t - s) for s in scan_stamps) > 1e-6]
        self.assertFalse(unknown, f"poses at stamps of no scan: {unknown[:5]}")
        # the counters come with each map: up to the last map's scan, every scan has a pose
        upto = self.maps[-1].header.stamp.to_sec() + 1e-6
        played = sum(1 for s in scan_stamps if s <= upto)
        posed = sum(1 for t in self.poses if t <= upto)
        self.assertEqual(posed + self.counters["scans_skipped"], played,
                         f"{posed} poses + {self.counters['scans_skipped']} skipped != {played} scans")

    def test_3_one_map_to_odom_per_stamp_and_the_clock_never_goes_back(self):
        self.assertGreater(len(self.tf_stamps), 10)
        repeated = sum(1 for c in self.tf_stamps.values() if c > 1)
        self.assertEqual(repeated, 0, f"map -> odom repeated at {repeated} stamps")
        # the bag's own /clock and rosbag play's (--clock) go out through one publisher, in order
        self.assertEqual(self.clock_back, [])

    def test_4_slam_pose_beats_odometry_on_the_relations(self):
        rels = [r for r in read_relations(self.data / DATASET / f"{DATASET}.relations")
                if self.plan.start <= r.t1 and r.t2 <= self.plan.end]
        self.assertGreater(len(rels), 20)
        # both on the relations the SLAM has poses for (a skipped scan has none), so equal poses score equal
        posed = np.array(sorted(self.poses))
        def has_pose(t):
            return bool(np.min(np.abs(posed - t)) <= 1e-6)
        scored = [r for r in rels if has_pose(r.t1) and has_pose(r.t2)]
        self.assertGreaterEqual(len(scored), 0.8 * len(rels), f"only {len(scored)} of {len(rels)} relations "
                                "have SLAM poses at both ends")
        odom = score({s.stamp: s.odom for s in self.plan.scans}, scored)
        slam = score(self.poses, scored, tol=1e-6)
        method = rospy.get_param(NODE + "/method", "?")
        lines = [f"# grid_slam ({method}) on {DATASET} scans 0..{SCANS - 1} ({self.plan.duration:.0f} s of log) played "
                 f"by slam_log.launch (playback {self.playback or 'default: grid_slam reads the bag'}); the {len(rels)} relations inside the slice",
                 f"slam_log_{DATASET}_relations: {len(rels)}",
                 f"slam_log_{DATASET}_scored: {slam.n} of {len(rels)} (one ending at a skipped scan has no SLAM pose)",
                 f"slam_log_{DATASET}_scans_skipped: {self.counters.get('scans_skipped')}",
                 f"slam_log_{DATASET}_odometry_trans_m: {odom.trans_mean:.5f} +- {odom.trans_std:.5f}",
                 f"slam_log_{DATASET}_odometry_rot_deg: {odom.rot_mean_deg:.3f} +- {odom.rot_std_deg:.3f}",
                 f"slam_log_{DATASET}_slam_trans_m: {slam.trans_mean:.5f} +- {slam.trans_std:.5f}",
                 f"slam_log_{DATASET}_slam_rot_deg: {slam.rot_mean_deg:.3f} +- {slam.rot_std_deg:.3f}"]
        RESULTS.mkdir(parents=True, exist_ok=True)
        suffix = f"_{self.playback}" if self.playback else ""
        (RESULTS / f"slam_log_{DATASET}{suffix}.txt").write_text("\n".join(lines) + "\n")
        print("\n".join(lines))
        figures = "\n" + "\n".join(lines)
        # clearly better, in both parts of the pose (a SLAM that only echoed odometry would score equal)
        self.assertLess(slam.trans_mean, 0.8 * odom.trans_mean, "SLAM no better than odometry (translation)"
                        + figures)
        self.assertLess(slam.rot_mean_deg, 0.8 * odom.rot_mean_deg, "SLAM no better than odometry (rotation)"
                        + figures)

    def test_5_trajectory_path_has_every_scan_and_beats_the_live_poses(self):
        self.assertTrue(self.paths, "no path on " + NODE + "/trajectory")
        last = self.paths[-1]
        self.assertEqual(last.header.frame_id, "map")
        traj = {p.header.stamp.to_sec(): (p.pose.position.x, p.pose.position.y,
                                          convert.quaternion_to_yaw(p.pose.orientation)) for p in last.poses}
        # every processed scan up to the last map, at the scan's stamp (600 < MAX_PATH_POSES: no thinning)
        upto = last.header.stamp.to_sec() + 1e-6
        live = {t: v for t, v in self.poses.items() if t <= upto}
        a, b = np.array(sorted(traj)), np.array(sorted(live))
        self.assertEqual(len(a), len(b), f"{len(a)} trajectory poses, {len(b)} scans posed")
        self.assertLess(float(np.max(np.abs(a - b))), 1e-6)          # the same scans' stamps
        # the optimised trajectory is at least as good as the poses published when each scan came
        stamps = np.array(sorted(traj))
        def has_pose(t):
            return bool(np.min(np.abs(stamps - t)) <= 1e-6)
        rels = [r for r in read_relations(self.data / DATASET / f"{DATASET}.relations")
                if self.plan.start <= r.t1 and r.t2 <= upto and has_pose(r.t1) and has_pose(r.t2)]
        self.assertGreater(len(rels), 20)
        optimised, at_the_time = score(traj, rels, tol=1e-6), score(live, rels, tol=1e-6)
        self.assertLessEqual(optimised.trans_mean, at_the_time.trans_mean + 0.005,
                             f"trajectory {optimised.trans_mean:.4f} m vs live poses {at_the_time.trans_mean:.4f} m")

    def test_6_the_paced_launch_maps_as_the_core_offline(self):
        """Every scan of the bag, in order, into GridSlam in this process (odometry and the laser mount read
        from the bag's tf as the node reads them): the node's last map has the same cells."""
        import rosbag
        from offload_nav.core.params import load_yaml
        from offload_nav.slam.grid_slam import GridSlam, SlamConfig, to_ros_occupancy
        last = self.maps[-1]
        odom, scans, mount = {}, [], None
        with rosbag.Bag(str(self.tmp / f"{DATASET}.bag")) as bag:
            for topic, msg, _ in bag.read_messages(topics=["/scan", "/tf", "/tf_static"]):
                if topic == "/scan":
                    scans.append(msg)
                    continue
                for t in msg.transforms:
                    tr = t.transform
                    pose = (tr.translation.x, tr.translation.y, convert.quaternion_to_yaw(tr.rotation))
                    if topic == "/tf_static":
                        mount = pose
                    else:
                        odom[t.header.stamp] = pose
        cfg = load_yaml(SlamConfig, PKG / "config" / "slam.yaml")
        cfg.method = rospy.get_param(NODE + "/method")
        cfg.laser_x, cfg.laser_y, cfg.laser_yaw = mount
        slam = GridSlam(cfg)
        for msg in scans:
            if msg.header.stamp > last.header.stamp:
                break
            slam.process(np.asarray(msg.ranges, dtype=np.float32), msg.angle_min, msg.angle_increment,
                         msg.range_min, msg.range_max, odom[msg.header.stamp], msg.header.stamp.to_sec(),
                         angle_max=msg.angle_max)
        g = slam.grid()
        self.assertEqual((last.info.width, last.info.height), (g.width, g.height))
        self.assertAlmostEqual(last.info.origin.position.x, g.origin_x, places=6)
        self.assertAlmostEqual(last.info.origin.position.y, g.origin_y, places=6)
        node_cells = np.asarray(last.data, dtype=np.int8)
        differ = int(np.count_nonzero(node_cells != to_ros_occupancy(g, "probabilistic")))
        self.assertEqual(differ, 0, f"{differ} of {len(node_cells)} cells differ from the offline map")


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "slam_log", SlamLog)
