"""``rosrun offload_nav log2bag LOG OUT.bag``: a CARMEN log (plain, .bz2 or .gz) as a rosbag grid_slam can map.

    log2bag aces.clf.bz2 aces.bag [--start-scan K] [--max-scans N] [--laser front|rear] [--range-max R]
    roslaunch offload_nav slam_log.launch bag:=$PWD/aces.bag

Topics (every message's bag time is its header stamp, the log's ipc timestamp):

``/scan``       sensor_msgs/LaserScan, frame ``laser``; +inf = no return (REP 117); header.seq 0, 1, ...
``/tf``         ``odom -> base_link`` from each scan's odometry and the ODOM lines between them
``/tf_static``  ``base_link -> laser`` (the log's laser mount), once at the first stamp, latched on play
``/clock``      rosgraph_msgs/Clock at every stamp, so a plain ``rosbag play`` drives sim time too

What to convert is planned by the ROS-free :mod:`offload_nav.slam.log_convert`; this module writes it. The
bag is written to ``OUT.tmp`` and renamed, so an interrupted conversion never leaves a half bag.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from dataclasses import dataclass

import genpy
import rosbag
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from tf2_msgs.msg import TFMessage

from offload_nav.ros import convert
from offload_nav.slam.carmen import CarmenLogError, Scan
from offload_nav.slam.log_convert import BagPlan, plan_log

SCAN_TOPIC, TF_TOPIC, TF_STATIC_TOPIC, CLOCK_TOPIC = "/scan", "/tf", "/tf_static", "/clock"
ODOM_FRAME, BASE_FRAME, LASER_FRAME = "odom", "base_link", "laser"


@dataclass
class BagCounts:
    scans: int = 0
    odometry: int = 0
    static: int = 0
    clock: int = 0


def stamp_of(seconds: float) -> genpy.Time:
    """One conversion for header stamps and bag times, so the two are equal to the nanosecond; rounded
    (genpy's from_sec truncates: 70.410399 would become 70.410398999)."""
    secs = math.floor(seconds)
    nsecs = round((seconds - secs) * 1e9)
    return genpy.Time(secs + nsecs // 1_000_000_000, nsecs % 1_000_000_000)


def scan_msg(scan: Scan, seq: int, scan_time: float) -> LaserScan:
    msg = LaserScan()
    msg.header.seq, msg.header.stamp, msg.header.frame_id = seq, stamp_of(scan.stamp), LASER_FRAME
    msg.angle_min = scan.angle_min
    msg.angle_increment = scan.angle_increment
    msg.angle_max = scan.angle_max
    msg.time_increment = 0.0          # CARMEN does not say: 0 asks nobody to de-skew the beams
    msg.scan_time = scan_time
    msg.range_min = scan.range_min
    msg.range_max = scan.range_max
    msg.ranges = scan.ranges.tolist()
    return msg


def tf_msg(seconds: float, parent: str, child: str, pose) -> TFMessage:
    x, y, yaw = pose
    return TFMessage([convert.transform(stamp_of(seconds), parent, child, x, y, 0.0, yaw)])


def _latched_header(topic: str, msg_class) -> dict:
    """rosbag play publishes a topic latched when its connection header says ``latching=1``, as a
    recorded /tf_static's does: a node started after the first stamp still gets the laser mount."""
    return {"topic": topic, "type": msg_class._type, "md5sum": msg_class._md5sum,
            "message_definition": msg_class._full_text, "callerid": "/log2bag", "latching": "1"}


def write_bag(plan: BagPlan, out: str) -> BagCounts:
    """Writes ``plan`` to ``out`` atomically (``out.tmp``, then renamed); returns the message counts."""
    counts = BagCounts()
    steps = [b.stamp - a.stamp for a, b in zip(plan.scans, plan.scans[1:])]
    scan_time = float(sorted(steps)[len(steps) // 2]) if steps else 0.0
    tmp = out + ".tmp"
    try:
        with rosbag.Bag(tmp, "w") as bag:
            for ev in plan.events():
                t = stamp_of(ev.stamp)
                if ev.kind == "clock":
                    bag.write(CLOCK_TOPIC, Clock(t), t)
                    counts.clock += 1
                elif ev.kind == "odom":
                    bag.write(TF_TOPIC, tf_msg(ev.stamp, ODOM_FRAME, BASE_FRAME, ev.payload), t)
                    counts.odometry += 1
                elif ev.kind == "scan":
                    bag.write(SCAN_TOPIC, scan_msg(ev.payload, ev.seq, scan_time), t)
                    counts.scans += 1
                else:
                    bag.write(TF_STATIC_TOPIC, tf_msg(ev.stamp, BASE_FRAME, LASER_FRAME, ev.payload), t,
                              connection_header=_latched_header(TF_STATIC_TOPIC, TFMessage))
                    counts.static += 1
        os.replace(tmp, out)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return counts


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="log2bag", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", help="CARMEN log: .clf / .log, plain, .bz2 or .gz")
    p.add_argument("out", help="the bag to write (replaced if it exists)")
    p.add_argument("--max-scans", type=int, default=None, metavar="N", help="convert at most N scans")
    p.add_argument("--start-scan", type=int, default=0, metavar="K", help="skip the log's first K scans")
    p.add_argument("--laser", choices=("front", "rear"), default="front",
                   help="front: FLASER / ROBOTLASER1 lines; rear: RLASER / ROBOTLASER2")
    p.add_argument("--range-max", type=float, default=None, metavar="R",
                   help="the laser's maximum range, m: readings at or beyond it are no-return (+inf). "
                        "Default: ROBOTLASER1's own, else the log's robot_<laser>_laser_max PARAM, else the "
                        "largest reading")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    if os.path.abspath(args.out) == os.path.abspath(args.log):
        print(f"log2bag: the output {args.out} is the log itself", file=sys.stderr)
        return 2
    try:
        plan = plan_log(args.log, start_scan=args.start_scan, max_scans=args.max_scans, laser=args.laser,
                        range_max=args.range_max)
    except CarmenLogError as exc:
        print(f"log2bag: {exc}", file=sys.stderr)
        return 1
    except ValueError as exc:
        print(f"log2bag: {exc}", file=sys.stderr)
        return 2
    for line in plan.warnings + plan.notes:
        print(f"log2bag: warning: {line}", file=sys.stderr)
    try:
        counts = write_bag(plan, args.out)
    except (OSError, rosbag.ROSBagException) as exc:
        print(f"log2bag: cannot write {args.out}: {exc}", file=sys.stderr)
        return 1
    print(f"log2bag: {args.out}: {plan.summary()}; {counts.clock} clock ticks")
    return 0
