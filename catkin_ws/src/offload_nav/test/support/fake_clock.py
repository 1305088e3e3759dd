"""Shared by the link graph checks (link_checks.py, link_faults_checks.py): this test node is the
rest of the system: it publishes /clock (sim time = t0 + wall seconds since start, in 1 ms steps) and
the robot's true position on /ground_truth/odom (50 Hz, world frame), in a thread."""
import threading
import time

import rospy
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock


class FakeClockAndRobot:
    def __init__(self, t0: float, position: tuple[float, float]):
        self.t0, self.wall0 = t0, time.monotonic()
        self.position = position           # may be changed while running
        self.stopped = False
        self.clock_pub = rospy.Publisher("/clock", Clock, queue_size=10)
        self.odom_pub = rospy.Publisher("/ground_truth/odom", Odometry, queue_size=10)
        threading.Thread(target=self._run, daemon=True).start()

    def now(self) -> float:
        return self.t0 + (time.monotonic() - self.wall0)

    def stop(self) -> None:
        self.stopped = True

    def _run(self) -> None:
        last_odom = 0.0
        while not self.stopped and not rospy.is_shutdown():
            t = self.now()
            self.clock_pub.publish(Clock(rospy.Time.from_sec(t)))
            if t - last_odom >= 0.02:
                last_odom = t
                msg = Odometry()
                msg.header.stamp, msg.header.frame_id = rospy.Time.from_sec(t), "world"
                msg.pose.pose.position.x, msg.pose.pose.position.y = self.position
                msg.pose.pose.orientation.w = 1.0
                self.odom_pub.publish(msg)
            time.sleep(0.001)
