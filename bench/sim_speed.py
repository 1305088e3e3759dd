#!/usr/bin/env python3
"""Simulator real-time factor with a 720-beam lidar at 10 Hz, in-process (no ROS) and through ROS.

in-process: JackalSim stepped as fast as one core allows while a reactive driver wanders the world.
ROS: the jackal_sim node at real_time_factor 0 under its own master; sim seconds (from /clock) per
wall second, measured while the node publishes everything it does in normal use.
Usage: python bench/sim_speed.py [--world dead_end.yaml] [--seconds 120] [--no-ros]
"""
import argparse
import os
import socket
import subprocess
import time

from _common import pin_to_one_core, report, unpin

from offload_nav.core.paths import resolve
from offload_nav.core.scan import front_clearance
from offload_nav.nav.wander import wander_command
from offload_nav.sim.jackal_sim import JackalSim, SimConfig
from offload_nav.world import load_world


def reactive_drive(sim: JackalSim, ranges) -> None:
    if ranges is not None:
        sim.command(*wander_command(front_clearance(ranges, sim.lidar.angles), speed=1.0))


def bench_inprocess(world_file: str, sim_seconds: float) -> float:
    sim = JackalSim(load_world(resolve(world_file, "worlds")), SimConfig(beams=720, scan_rate=10.0))
    sim.command(1.0, 0.0)
    t0, s0 = time.perf_counter(), sim.time
    while sim.time - s0 < sim_seconds:
        res = sim.step()
        reactive_drive(sim, res.scan)
    rtf = (sim.time - s0) / (time.perf_counter() - t0)
    sim.close()
    return rtf


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def bench_ros(world_file: str, wall_seconds: float) -> float:
    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1")
    os.environ.update(ROS_MASTER_URI=env["ROS_MASTER_URI"], ROS_IP="127.0.0.1")
    launch = subprocess.Popen(["roslaunch", "-p", str(port), "offload_nav", "sim.launch", f"world:={world_file}",
                               "real_time_factor:=0"], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, preexec_fn=unpin)
    try:
        import rospy
        from geometry_msgs.msg import Twist
        from rosgraph_msgs.msg import Clock
        rospy.init_node("sim_speed_bench", anonymous=True, disable_signals=True)
        latest = {}
        rospy.Subscriber("/clock", Clock, lambda m: latest.__setitem__("t", m.clock.to_sec()), queue_size=1)
        cmd = rospy.Publisher("/cmd_vel", Twist, queue_size=1)
        deadline = time.time() + 60
        while "t" not in latest and time.time() < deadline:
            time.sleep(0.1)
        if "t" not in latest:
            raise RuntimeError("no /clock from jackal_sim within 60 s")
        time.sleep(2.0)   # let the clippers connect
        w0, s0 = time.time(), latest["t"]
        twist = Twist()
        twist.angular.z = 0.5
        while time.time() - w0 < wall_seconds:
            cmd.publish(twist)
            time.sleep(0.05)
        rtf = (latest["t"] - s0) / (time.time() - w0)
        rospy.signal_shutdown("done")
        return rtf
    finally:
        launch.terminate()
        launch.wait(timeout=30)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--world", default="dead_end.yaml")
    ap.add_argument("--seconds", type=float, default=120.0, help="simulated seconds in-process")
    ap.add_argument("--ros-seconds", type=float, default=15.0, help="wall seconds through ROS")
    ap.add_argument("--no-ros", action="store_true")
    args = ap.parse_args()
    core = pin_to_one_core()
    figures = {"sim_rtf_inprocess": round(bench_inprocess(args.world, args.seconds), 1)}
    if not args.no_ros:
        figures["sim_rtf_ros"] = round(bench_ros(args.world, args.ros_seconds), 1)
    report("sim_speed", figures, [f"world {args.world}, 720 beams at 10 Hz, 50 Hz steps; in-process pinned to "
                                  f"core {core}; ROS: jackal_sim + 2 clippers at real_time_factor 0 (all cores)"])


if __name__ == "__main__":
    main()
