#!/usr/bin/env python3
"""rostest checks of grid_slam started with no parameters (launched by grid_slam_standalone.test; see
there): what slam_gmapping offers, on a recorded log."""
import shutil
import subprocess
import sys
import tempfile
import time
import unittest
from pathlib import Path

import numpy as np
import rospy
import rostest
import tf2_ros
from nav_msgs.msg import MapMetaData, OccupancyGrid
from nav_msgs.srv import GetMap

from offload_nav.cli.log2bag import write_bag
from offload_nav.slam.log_convert import plan_log

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # test/: the helpers in test/support
from support.datasets import slam_datasets  # noqa: E402

DATASET, SCANS, RATE = "aces", 300, 4.0
PLAY_LIMIT = 60.0          # wall seconds for the playback (~18 s of log at 4x)


class Standalone(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("grid_slam_standalone_checks")
        cls.tmp = Path(tempfile.mkdtemp(prefix="grid_slam_standalone_"))
        cls.plan = plan_log(slam_datasets() / DATASET / f"{DATASET}.clf.bz2", max_scans=SCANS)
        bag = cls.tmp / f"{DATASET}.bag"
        write_bag(cls.plan, str(bag))
        cls.tf_buffer = tf2_ros.Buffer(cache_time=rospy.Duration(600.0))
        cls.tf_listener = tf2_ros.TransformListener(cls.tf_buffer)
        cls.play_log = open(cls.tmp / "play.log", "w")
        cls.play = subprocess.Popen(["rosbag", "play", "--clock", "--wait-for-subscribers", "-q", "-r", str(RATE),
                                     str(bag)], stdout=cls.play_log, stderr=subprocess.STDOUT)
        try:
            cls.play.wait(timeout=PLAY_LIMIT)
        except subprocess.TimeoutExpired:
            pass
        time.sleep(1.0)
        # subscribed after the playback: a latched topic hands its last message to a late subscriber
        cls.map = rospy.wait_for_message("map", OccupancyGrid, timeout=10.0)
        cls.meta = rospy.wait_for_message("map_metadata", MapMetaData, timeout=10.0)

    @classmethod
    def tearDownClass(cls):
        if cls.play.poll() is None:
            cls.play.terminate()
            cls.play.wait(timeout=10)
        cls.play_log.close()
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def test_0_the_bag_played_to_its_end(self):
        self.assertEqual(self.play.poll(), 0, (self.tmp / "play.log").read_text()[-2000:])

    def test_1_public_latched_map_is_trinary_and_covers_the_log(self):
        self.assertEqual(rospy.resolve_name("map"), "/map")
        m = self.map
        self.assertEqual(m.header.frame_id, "map")
        data = np.asarray(m.data, dtype=np.int8)
        self.assertEqual(len(data), m.info.width * m.info.height)
        self.assertEqual(set(np.unique(data).tolist()), {-1, 0, 100})
        area = lambda v: int(np.count_nonzero(data == v)) * m.info.resolution ** 2   # noqa: E731
        # ACES' first minute: corridors seen by a 180-degree laser; tens of m^2 free, walls occupied
        self.assertGreater(area(0), 50.0)
        self.assertGreater(area(100), 2.0)
        self.assertGreaterEqual(m.header.stamp.to_sec(), self.plan.end - 1.5)

    def test_2_map_metadata_describes_the_map(self):
        self.assertEqual((self.meta.width, self.meta.height, self.meta.resolution),
                         (self.map.info.width, self.map.info.height, self.map.info.resolution))
        self.assertEqual(self.meta.origin, self.map.info.origin)

    def test_3_dynamic_map_service_returns_the_map(self):
        rospy.wait_for_service("dynamic_map", timeout=5.0)
        got = rospy.ServiceProxy("dynamic_map", GetMap)().map
        self.assertEqual(got.info, self.map.info)
        self.assertEqual(bytes(np.asarray(got.data, np.int8)), bytes(np.asarray(self.map.data, np.int8)))

    def test_4_map_to_odom_on_tf(self):
        # the broadcast goes on after the log: map -> odom at the latest stamp, no parameter needed
        t = self.tf_buffer.lookup_transform("map", "odom", rospy.Time(0), rospy.Duration(5.0))
        self.assertEqual((t.header.frame_id, t.child_frame_id), ("map", "odom"))
        self.assertGreaterEqual(t.header.stamp.to_sec(), self.plan.end - 1.0)


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "grid_slam_standalone", Standalone)
