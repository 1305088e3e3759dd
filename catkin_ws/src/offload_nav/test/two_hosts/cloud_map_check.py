#!/usr/bin/env python3
"""Runs on the robot host: requests offloading and waits for a cloud map that crossed from the cloud
host; prints where /cloud_slam runs. Exit 0 on success."""
import sys
import xmlrpc.client

import rosgraph
import rospy
from nav_msgs.msg import OccupancyGrid
from std_msgs.msg import Bool

rospy.init_node("two_hosts_check")
pub = rospy.Publisher("offload_request", Bool, queue_size=1, latch=True)
pub.publish(Bool(True))
try:
    msg = rospy.wait_for_message("cloud_map", OccupancyGrid, timeout=60)
except rospy.ROSException as exc:
    print(f"NO CLOUD MAP: {exc}")
    sys.exit(1)
master = rosgraph.Master("/two_hosts_check")
uri = master.lookupNode("/cloud_slam")
known = sum(1 for v in msg.data if v >= 0)
print(f"CLOUD MAP {msg.info.width}x{msg.info.height} known {known} from /cloud_slam at {uri}")
sys.exit(0 if known > 100 else 1)
