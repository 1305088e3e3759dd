#!/usr/bin/env python3
"""rostest: every node of the full system fed malformed messages on every input topic mid-mission.

The topics are found from the master (whatever the remappings), so a new subscriber is covered too.
Every node must keep its process (same PID: a respawn would hide a crash) and the robot must still
reach the goal. Figures go to the reliability log."""
import math
import sys
import time
import unittest
from pathlib import Path

from offload_nav.ros.action_client import SimpleActionClient
import rosgraph
import rospy
import rostest
from geometry_msgs.msg import Twist
from move_base_msgs.msg import MoveBaseAction, MoveBaseGoal
from nav_msgs.msg import OccupancyGrid, Odometry
from sensor_msgs.msg import LaserScan, Temperature

from offload_nav.core.paths import resolve
from offload_nav.msg import LinkState, MapFeatures
from offload_nav.world import load_world

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # test/: the helpers in test/support
from support.fault_helpers import pid_of, wait_for_subscribers  # noqa: E402
from support.reliability_log import record  # noqa: E402


NAN, INF = float("nan"), float("inf")


def scan(n=720, value=1.0, **fields):
    msg = LaserScan(angle_min=-math.pi, angle_max=math.pi - 2 * math.pi / 720, angle_increment=2 * math.pi / 720,
                    range_min=0.15, range_max=12.0)
    msg.ranges = [value] * n
    for k, v in fields.items():
        setattr(msg, k, v)
    msg.header.frame_id = "laser"
    return msg


def bad_scans():
    return [scan(value=NAN), scan(value=INF), scan(value=-INF), scan(value=-1.0), scan(n=0),
            scan(n=360), scan(n=1441), scan(angle_increment=0.0), scan(angle_increment=-0.01),
            scan(angle_max=-4.0), scan(angle_min=NAN), scan(range_min=5.0, range_max=1.0),
            scan(range_max=NAN), scan(range_max=-1.0), scan(n=200000), scan(intensities=[1.0] * 7)]


def odometry(x=0.0, vx=0.0, qw=1.0, frame="odom"):
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = frame, "base_link"
    msg.pose.pose.position.x, msg.pose.pose.orientation.w, msg.twist.twist.linear.x = x, qw, vx
    return msg


def bad_odometry():
    return [odometry(x=NAN), odometry(vx=NAN), odometry(vx=INF), odometry(qw=0.0), odometry(qw=NAN),
            odometry(frame="")]


def twist(vx=0.0, wz=0.0):
    msg = Twist()
    msg.linear.x, msg.angular.z = vx, wz
    return msg


def bad_twists():
    return [twist(vx=NAN), twist(wz=INF), twist(vx=-INF, wz=NAN)]


def grid(w=10, h=10, res=0.05, n=None, value=0, ox=0.0, frame="map"):
    msg = OccupancyGrid()
    msg.header.frame_id = frame
    msg.info.width, msg.info.height, msg.info.resolution = w, h, res
    msg.info.origin.position.x = ox
    msg.info.origin.orientation.w = 1.0
    msg.data = [value] * (w * h if n is None else n)
    return msg


def bad_grids():
    return [grid(n=7), grid(w=0, h=0), grid(res=0.0), grid(res=NAN), grid(res=-0.05), grid(ox=NAN),
            grid(value=120), grid(frame="nowhere"), grid(w=100000, h=100000, n=4)]


def bad_temperatures():
    return [Temperature(temperature=v) for v in (NAN, -INF, INF, 1e9)]


def bad_links():
    return [LinkState(up=True, distance=NAN, distance_to_edge=NAN), LinkState(up=True, distance=-5.0,
            distance_to_edge=INF, capacity_bps=NAN, latency_s=-1.0, loss_probability=2.0)]


def bad_features():
    return [MapFeatures(known_fraction_near=NAN, information_gain=INF, cloud_map_age=NAN),
            MapFeatures(known_fraction_near=-3.0, information_gain=-1e9, cloud_map_age=-INF)]


BATTERY = {"sensor_msgs/LaserScan": (LaserScan, bad_scans), "nav_msgs/Odometry": (Odometry, bad_odometry),
           "geometry_msgs/Twist": (Twist, bad_twists), "nav_msgs/OccupancyGrid": (OccupancyGrid, bad_grids),
           "sensor_msgs/Temperature": (Temperature, bad_temperatures),
           "offload_nav/LinkState": (LinkState, bad_links), "offload_nav/MapFeatures": (MapFeatures, bad_features)}


class BadInputGraph(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("bad_input_checks")
        cls.me = rospy.get_name()
        cls.master = rosgraph.Master(cls.me)

    def pids(self) -> dict:
        return {node: pid_of(node) for node in self.nodes()}     # None: gone, counted as a crash below

    def nodes(self) -> set:
        pubs, subs, srvs = self.master.getSystemState()
        names = {n for _, ns in pubs + subs + srvs for n in ns}
        return {n for n in names if n not in (self.me, "/rosout")}

    def targets(self) -> list:
        """(topic, type) of every topic a system node subscribes to, for the types in BATTERY."""
        _, subs, _ = self.master.getSystemState()
        types = dict(self.master.getTopicTypes())
        out = []
        for topic, nodes in subs:
            kind = types.get(topic)
            if kind in BATTERY and set(nodes) - {self.me, "/rosout"} and topic != "/clock":
                out.append((topic, kind))
        return sorted(out)

    def test_malformed_messages_everywhere_mid_mission(self):
        world = load_world(resolve("open_room.yaml", "worlds"))
        client = SimpleActionClient("move_base", MoveBaseAction)
        self.assertTrue(client.wait_for_server(rospy.Duration(60)), "no move_base action server")
        rospy.sleep(3.0)                       # every node up and subscribed
        before = self.pids()
        self.assertGreaterEqual(len(before), 7, f"too few nodes: {sorted(before)}")
        goal = MoveBaseGoal()
        goal.target_pose.header.frame_id = "world"
        goal.target_pose.header.stamp = rospy.Time.now()
        goal.target_pose.pose.position.x, goal.target_pose.pose.position.y = world.goal
        goal.target_pose.pose.orientation.w = 1.0
        client.send_goal(goal)
        rospy.sleep(4.0)                       # under way

        targets = self.targets()
        self.assertGreaterEqual(len(targets), 8, f"input topics found: {targets}")
        pubs = {t: rospy.Publisher(t, BATTERY[k][0], queue_size=50) for t, k in targets}
        for topic, pub in pubs.items():        # the nodes connect to these second publishers
            self.assertGreater(wait_for_subscribers(pub), 0, f"nothing subscribed to {topic}")
        sent = 0
        for _round in range(2):
            for topic, kind in targets:
                for msg in BATTERY[kind][1]():
                    if hasattr(msg, "header"):
                        msg.header.stamp = rospy.Time.now()
                    pubs[topic].publish(msg)
                    sent += 1
                    time.sleep(0.01)
            rospy.sleep(1.0)
        for p in pubs.values():
            p.unregister()
        print(f"sent {sent} malformed messages on {len(targets)} topics: {[t for t, _ in targets]}", flush=True)

        finished = client.wait_for_result(rospy.Duration(150))
        state = client.get_state()
        rospy.sleep(1.0)
        after = self.pids()
        crashed = sorted(n for n, pid in before.items() if after.get(n) != pid)
        record("malformed_messages_full_system", inputs=sent, runs=int(finished and state == 3),
               crashes=len(crashed))
        self.assertEqual(crashed, [], f"nodes died or restarted after malformed input: {crashed}")
        self.assertTrue(finished, "the mission did not end after the malformed input")
        self.assertEqual(state, 3, f"the goal ended in state {state} ({client.get_goal_status_text()}), "
                                   "not SUCCEEDED")


if __name__ == "__main__":
    rostest.rosrun("offload_nav", "bad_input_graph", BadInputGraph)
