#!/usr/bin/env python3
"""rostest checks of grid_slam's map -> odom on a slow /clock (launched by slam_tf.test).

This node publishes /clock in steps of 0.13 s (ACES' scan period; grid_slam's tf_rate period is 0.05 s), as
a bag's own /clock does, and reads the raw /tf: rospy's timer fires two or three times per such step,
all at one now(), and every repeated stamp is a TF_REPEATED_DATA warning in each tf listener."""
import collections
import time
import unittest

import rospy
import rostest
from rosgraph_msgs.msg import Clock
from tf2_msgs.msg import TFMessage

STEP = 0.13          # sim seconds per /clock message: more than 2 periods of the 20 Hz timer
TICKS = 120


class SlamTf(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("slam_tf_checks")
        cls.stamps = []     # map -> odom stamps as received, ns
        cls.clock = rospy.Publisher("/clock", Clock, queue_size=10)
        rospy.Subscriber("/tf", TFMessage, cls.on_tf, queue_size=1000)
        deadline, t = time.monotonic() + 60.0, 50.0
        while time.monotonic() < deadline and not cls.stamps:   # grid_slam is up and publishing
            cls.tick(t)
            t += STEP
        assert cls.stamps, "no map -> odom from grid_slam within 60 s"

    @classmethod
    def on_tf(cls, msg):
        for t in msg.transforms:
            if t.header.frame_id == "map" and t.child_frame_id == "odom":
                cls.stamps.append(t.header.stamp.to_nsec())

    @classmethod
    def tick(cls, t):
        cls.clock.publish(Clock(rospy.Time.from_sec(t)))
        time.sleep(0.03)    # wall time for the timer to fire as often as it will at this stamp

    def run_clock(self, t0):
        """TICKS steps from t0; the map -> odom stamps published meanwhile."""
        n = len(self.stamps)
        for i in range(TICKS):
            self.tick(t0 + i * STEP)
        time.sleep(0.5)
        return self.stamps[n:]

    def test_1_one_map_to_odom_per_stamp_on_a_slow_clock(self):
        stamps = self.run_clock(100.0)
        repeated = {s: c for s, c in collections.Counter(stamps).items() if c > 1}
        self.assertEqual(len(repeated), 0, f"map -> odom repeated at {len(repeated)} stamps (of {len(stamps)} sent), "
                                   f"e.g. {sorted(repeated.items())[:3]}")
        self.assertGreater(len(stamps), 10, "map -> odom stopped on the slow clock")
        self.assertEqual(stamps, sorted(stamps))

    def test_2_map_to_odom_goes_on_after_the_clock_goes_back(self):
        self.run_clock(200.0)
        stamps = self.run_clock(150.0)          # a bag played again
        self.assertGreater(len([s for s in stamps if s < 160e9]), 10, "no map -> odom after the clock went back")
        self.assertEqual(len(stamps), len(set(stamps)))


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "slam_tf", SlamTf)
