#!/usr/bin/env python3
"""rostest checks of the graph under load (launched by load.test): 40 Hz scans of 1440 beams.

The robot drives a circle for ``~window`` sim seconds with the link on. robot_slam (ICP on 1.2 m
scans) should keep up; cloud_slam runs RBPF with many particles on 12 m scans, more work per scan
than the 25 ms between scans on a 2-core machine, so it must skip scans (work on the newest, queue nothing) and
say so on ``cloud_slam/scans_skipped``. Asserted: behaviour, not speed: no node dies, scans have 1440
beams at 40 Hz sim time, the clipped scans are the raw scans clipped, both SLAMs keep publishing maps,
each processed scan is the newest one (no queue builds up), and the skip counts they report match
the gaps seen here.
"""
import sys
import time
import unittest
from pathlib import Path

import numpy as np
import rosnode
import rospy
import rostest
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import OccupancyGrid
from rospy.numpy_msg import numpy_msg
from sensor_msgs.msg import LaserScan
from std_msgs.msg import UInt64

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # test/: the helpers in test/support
from support.fault_helpers import pid_of  # noqa: E402
from support.reliability_log import record  # noqa: E402
from support import perf  # noqa: E402


NODES = ["/jackal_sim", "/scan_clipper_local", "/scan_clipper_cloud", "/robot_slam", "/cloud_slam", "/cloud_link",
         "/map_fusion"]
SCANS = {"scan": None, "scan_local": 1.2, "scan_cloud": 12.0}
SLAMS = {"robot_slam": "scan_local", "cloud_slam": "cloud/scan"}
DATA = {}


def collect(window: float):
    scans = {t: {} for t in list(SCANS) + ["cloud/scan"]}     # topic -> {stamp ns: ranges (or None)}
    meta = {}
    poses = {s: [] for s in SLAMS}       # (arrival sim s, stamp sim s)
    maps = {s: [] for s in SLAMS}        # (arrival sim s, stamp sim s)
    skipped = {s: [] for s in SLAMS}     # (arrival sim s, count)
    dropped = {s: [] for s in SLAMS}     # (arrival sim s, count)

    def on_scan(msg, topic):
        keep = topic != "cloud/scan"
        scans[topic][msg.header.stamp.to_nsec()] = np.array(msg.ranges, dtype=np.float32) if keep else None
        meta[topic] = (len(msg.ranges), msg.range_max, msg.scan_time, msg.header.frame_id)

    subs = [rospy.Subscriber(t, numpy_msg(LaserScan), on_scan, callback_args=t, queue_size=500, buff_size=2 ** 24)
            for t in scans]
    for s in SLAMS:
        subs.append(rospy.Subscriber(f"{s}/pose", PoseStamped, lambda m, s=s: poses[s].append(
            (rospy.Time.now().to_sec(), m.header.stamp.to_sec())), queue_size=500))
        subs.append(rospy.Subscriber(f"{s}/map", OccupancyGrid, lambda m, s=s: maps[s].append(
            (rospy.Time.now().to_sec(), m.header.stamp.to_sec())), queue_size=10))
        subs.append(rospy.Subscriber(f"{s}/scans_skipped", UInt64, lambda m, s=s: skipped[s].append(
            (rospy.Time.now().to_sec(), m.data)), queue_size=50))
        subs.append(rospy.Subscriber(f"{s}/scans_dropped", UInt64, lambda m, s=s: dropped[s].append(
            (rospy.Time.now().to_sec(), m.data)), queue_size=50))
    cmd = rospy.Publisher("cmd_vel", Twist, queue_size=1)
    twist = Twist()
    twist.linear.x, twist.angular.z = 0.4, 0.3     # a 1.3 m circle left of the dead end's start: no wall
    deadline = time.monotonic() + 30.0              # jackal_sim listens before the drive starts
    while cmd.get_num_connections() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    t0 = rospy.Time.now().to_sec()
    while rospy.Time.now().to_sec() - t0 < window and not rospy.is_shutdown():
        cmd.publish(twist)
        rospy.sleep(0.1)
    cmd.publish(Twist())
    t1 = rospy.Time.now().to_sec()
    rospy.sleep(0.5)
    for sub in subs:
        sub.unregister()
    return dict(scans=scans, meta=meta, poses=poses, maps=maps, skipped=skipped, dropped=dropped, t0=t0, t1=t1)


class LoadGraph(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("load_checks")
        deadline = rospy.Time.now() + rospy.Duration(60.0)
        while rospy.Time.now() < deadline and not all(n in rosnode.get_node_names() for n in NODES):
            rospy.sleep(0.5)
        rospy.wait_for_message("cloud_slam/map", OccupancyGrid, timeout=60)
        rospy.wait_for_message("robot_slam/map", OccupancyGrid, timeout=60)
        cls.pids = {n: pid_of(n) for n in NODES}
        DATA.update(collect(float(rospy.get_param("~window", 20.0))))
        summary = {s: (len(DATA["poses"][s]), DATA["skipped"][s][-1][1] if DATA["skipped"][s] else None)
                   for s in SLAMS}
        print(f"sim window {DATA['t1'] - DATA['t0']:.1f} s; scans per topic "
              f"{ {t: len(v) for t, v in DATA['scans'].items()} }; (processed, skipped) {summary}", flush=True)

    def window(self):
        return DATA["t1"] - DATA["t0"]

    def test_1_scans_have_1440_beams_at_40_hz(self):
        for topic, limit in SCANS.items():
            n, rmax, scan_time, frame = DATA["meta"][topic]
            self.assertEqual(n, 1440, topic)
            self.assertAlmostEqual(scan_time, 0.025, places=6, msg=topic)
            self.assertEqual(frame, "laser")
            if limit is not None:
                self.assertAlmostEqual(rmax, limit, places=5, msg=topic)
            stamps = np.array(sorted(DATA["scans"][topic])) * 1e-9
            inside = stamps[(stamps >= DATA["t0"]) & (stamps <= DATA["t1"])]
            rate = (len(inside) - 1) / (inside[-1] - inside[0])
            print(f"{topic}: {rate:.1f} Hz of sim time", flush=True)
            if perf.enabled():      # a loaded host's subscribers drop scans: fewer arrive here
                self.assertAlmostEqual(rate, 40.0, delta=2.0, msg=f"{topic}: {rate:.1f} Hz of sim time")

    def test_2_clipped_scans_are_the_raw_scans_clipped(self):
        raw = DATA["scans"]["scan"]
        for topic in ("scan_local", "scan_cloud"):
            limit = SCANS[topic]
            pairs = [(raw[k], v) for k, v in DATA["scans"][topic].items() if k in raw]
            self.assertGreater(len(pairs), 0.9 * len(DATA["scans"][topic]), f"{topic}: stamps unmatched")
            for r, c in pairs:
                finite = np.isfinite(c)
                self.assertTrue(np.all(c[finite] < limit), topic)
                short = np.isfinite(r) & (r < limit)
                np.testing.assert_array_equal(c[short], r[short])
                self.assertTrue(np.all(np.isposinf(c[np.isfinite(r) & (r >= limit)])), topic)
                self.assertTrue(np.all(np.isposinf(c[np.isposinf(r)])), topic)

    def test_3_both_slams_keep_publishing_maps(self):
        """Maps keep coming on any host; at least one every 2 s of sim time, without a gap of 3 s, only
        on an idle one (`make perf`): a saturated host stretches the SLAM's keyframes."""
        for s in SLAMS:
            stamps = np.array([t for _, t in DATA["maps"][s] if DATA["t0"] <= t <= DATA["t1"] + 0.5])
            self.assertGreaterEqual(len(stamps), 2, f"{s}: {len(stamps)} maps")
            edges = np.concatenate([[DATA["t0"]], stamps, [DATA["t1"]]])
            print(f"{s}: {len(stamps)} maps in {self.window():.1f} s, longest gap "
                  f"{float(np.max(np.diff(edges))):.2f} s", flush=True)
            if perf.enabled():
                self.assertGreaterEqual(len(stamps), 0.5 * self.window(), f"{s}: {len(stamps)} maps")
                self.assertLess(float(np.max(np.diff(edges))), 3.0, f"{s}: a gap without maps")

    def test_4_each_processed_scan_was_the_newest(self):
        """A node that queued would work through old scans, each stamped long before it finished the
        previous one; a node that skips takes the newest scan when it is free, so every processed scan
        is stamped at most about one scan period before the previous processed scan's result (pose)
        came out. Speed-independent: the lag itself is the node's time per scan.

        Once its queue has filled, a node that queues processes nearly every scan stale. A skipping node
        does so only when the host stalls its input or this observer (the previous result is then
        seen late here): on a saturated 2-core host that was a few % of the scans, so up to
        10 % is allowed, and the median scan must be fresh."""
        for s in SLAMS:
            p = np.array([(a, st) for a, st in DATA["poses"][s] if DATA["t0"] <= a <= DATA["t1"]])
            self.assertGreater(len(p), 2, f"{s}: {len(p)} scans processed")
            if perf.enabled():      # throughput: the host's speed
                self.assertGreater(len(p), 0.25 * self.window(), f"{s}: {len(p)} scans processed")
            lag = p[:, 0] - p[:, 1]
            age = p[:-1, 0] - p[1:, 1]              # how long before the previous result a scan was stamped
            stale = age > 0.1
            print(f"{s}: {len(p)} processed, lag median {np.median(lag):.3f} s, max {lag.max():.3f} s; "
                  f"{int(stale.sum())} processed scans stamped > 0.1 s before the previous result "
                  f"(median {np.median(age):.3f} s)", flush=True)
            self.assertLessEqual(int(stale.sum()), 2 + 0.10 * len(p), f"{s}: it works through a queue")
            self.assertLess(float(np.median(age)), 0.1, f"{s}: it works through a queue")
            self.assertLess(float(lag.max()), 10.0, f"{s}: a scan waited {lag.max():.2f} s")

    def test_5_skipped_scans_are_reported(self):
        """The node publishes its counts right after a map, in the same scan callback: the map's stamp is
        the scan the counts were taken at. Between two such reports, the scans this test saw on the node's
        input minus those it processed (its poses) are the ones it skipped or dropped."""
        for s, topic in SLAMS.items():
            def at_map(reports):
                out = {}
                for a, k in reports:
                    near = [(abs(ma - a), st) for ma, st in DATA["maps"][s]]
                    d, st = min(near) if near else (1e9, None)
                    if d < 0.2 and DATA["t0"] <= st <= DATA["t1"]:
                        out[st] = k
                return out
            skipped, dropped = at_map(DATA["skipped"][s]), at_map(DATA["dropped"][s])
            both = sorted(set(skipped) & set(dropped))
            self.assertGreaterEqual(len(both), 2, f"{s}: too few scans_skipped / scans_dropped reports")
            s1, s2 = both[0], both[-1]
            inputs = np.array(sorted(DATA["scans"][topic])) * 1e-9
            processed = np.array([st for _, st in DATA["poses"][s]])
            n_in = int(np.count_nonzero((inputs > s1 + 1e-6) & (inputs < s2 - 1e-6)))
            n_done = int(np.count_nonzero((processed > s1 + 1e-6) & (processed < s2 - 1e-6)))
            reported = (skipped[s2] - skipped[s1]) + (dropped[s2] - dropped[s1])
            print(f"{s}: between the reports at {s1:.2f} s and {s2:.2f} s: {n_in} scans in, {n_done} processed, "
                  f"{n_in - n_done} not; it reports {skipped[s2] - skipped[s1]} skipped + "
                  f"{dropped[s2] - dropped[s1]} dropped", flush=True)
            self.assertLessEqual(abs(reported - (n_in - n_done)), 2 + 0.02 * n_in,
                                 f"{s}: reports {reported} skipped/dropped, {n_in - n_done} seen")
        inputs = len(DATA["scans"]["cloud/scan"])
        if len(DATA["poses"]["cloud_slam"]) < 0.9 * inputs:     # overloaded, as meant: it skips
            self.assertGreater(DATA["skipped"]["cloud_slam"][-1][1], 0)

    def test_6_no_node_died(self):
        now = {n: pid_of(n) for n in NODES}
        changed = [n for n in NODES if now[n] is None or now[n] != self.pids[n]]
        record("load_graph", runs=1, crashes=len(changed), faults=0, lost=0)
        self.assertFalse(changed, f"nodes died or were respawned: {changed}")


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "load_graph", LoadGraph)
