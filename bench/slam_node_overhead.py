#!/usr/bin/env python3
"""grid_slam's own cost per scan on a real log, beyond the SLAM core's: slam_log.launch on a bag of --scans
scans of --log made with log2bag's functions, with --playback node (grid_slam reads the bag, the launch's
default) or rosbag (the live path: rosbag play on the topics paced by the node's ~progress, every scan
queued by ~process_all). The node publishes ~update_time_ms (its whole per-scan callback: scan check, odometry tf
lookup, conversion, SLAM update, pose) and ~core_time_ms (GridSlam.last_update_ms, the C++ core's wall
time) for every scan: overhead = update - core. Also the wall time of the whole log (scans per second)
and the scan counts of ~status (skipped and dropped must be 0).
Usage: python bench/slam_node_overhead.py [--log fr079] [--scans 600] [--method graph] [--playback node]
"""
import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from _common import host_reference_ms, report, unpin
from _launch import measure_under_launch

from offload_nav.cli.log2bag import write_bag
from offload_nav.core.paths import slam_datasets
from offload_nav.slam.log_convert import plan_log

WARMUP = 5                  # the first scans (the SLAM built, the first keyframes) left out

LAUNCH = """<launch>
  <include file="$(find offload_nav)/launch/slam_log.launch">
    <arg name="bag" value="{bag}"/>
    <arg name="method" value="{method}"/>
    <arg name="playback" value="{playback}"/>
  </include>
</launch>
"""


def say(msg: str) -> None:
    print(f"[slam_node_overhead] {msg}", flush=True)


def listen(master_uri: str, n_scans: int, timeout: float, out) -> None:
    """Child process: every scan's update and core time, and the last ~status."""
    unpin()
    os.environ.update(ROS_MASTER_URI=master_uri, ROS_IP="127.0.0.1")
    import rospy
    from std_msgs.msg import Float64
    from offload_nav.msg import SlamStatus
    rospy.init_node("slam_node_overhead_bench", anonymous=True, disable_signals=True)
    got = {"update": [], "core": [], "status": None, "first": None, "last": None}

    def on_time(kind):
        def cb(m):
            got[kind].append(m.data)
            if kind == "update":
                got["first"] = got["first"] or time.perf_counter()
                got["last"] = time.perf_counter()
        return cb

    for kind in ("update", "core"):
        rospy.Subscriber(f"/robot_slam/{kind}_time_ms", Float64, on_time(kind), queue_size=100000)
    rospy.Subscriber("/robot_slam/status", SlamStatus, lambda m: got.__setitem__("status", m), queue_size=10)
    def counted():
        st = got["status"]
        return st is not None and st.processed + st.skipped + st.dropped >= n_scans

    t0 = time.time()
    while time.time() - t0 < timeout and not counted():
        time.sleep(0.2)
    time.sleep(1.0)     # the last timing messages
    st = got["status"]
    out.put({"update": got["update"], "core": got["core"],
             "wall": (got["last"] or 0) - (got["first"] or 0),
             "status": None if st is None else (st.processed, st.skipped, st.dropped)})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", default="fr079", choices=("fr079", "aces"))
    ap.add_argument("--scans", type=int, default=600)
    ap.add_argument("--method", default="graph", choices=("icp", "rbpf", "graph"))
    ap.add_argument("--playback", default="node", choices=("node", "rosbag"))
    ap.add_argument("--timeout", type=float, default=400.0)
    args = ap.parse_args()
    plan = plan_log(slam_datasets() / args.log / f"{args.log}.clf.bz2", max_scans=args.scans)
    with tempfile.TemporaryDirectory(prefix="slam_node_overhead_") as tmp:
        bag = Path(tmp) / f"{args.log}.bag"
        write_bag(plan, str(bag))
        say(f"{len(plan.scans)} scans of {args.log} ({plan.duration:.0f} s of log), method {args.method}")
        # fork, not spawn: a spawned child gets this process' sys.path, where catkin's devel __init__ put
        # the source tree first, without the generated offload_nav.msg (as bench/load.py)
        got, _ = measure_under_launch(LAUNCH.format(bag=bag, method=args.method, playback=args.playback), "slam_node_overhead_", listen,
                                      (len(plan.scans), args.timeout), timeout=args.timeout + 30,
                                      start_method="fork", say=say)
    n = min(len(got["update"]), len(got["core"]))
    if n <= WARMUP:
        raise SystemExit(f"only {n} timed scans from the node")
    upd, core = np.array(got["update"][WARMUP:n]), np.array(got["core"][WARMUP:n])
    over = upd - core
    name = f"slam_node_{args.log}_{args.method}_{args.playback}"
    figures = {
        f"{name}_scans_timed": n - WARMUP,
        f"{name}_core_ms_mean": f"{core.mean():.2f}",
        f"{name}_update_ms_mean": f"{upd.mean():.2f}",
        f"{name}_overhead_ms_mean": f"{over.mean():.3f}",
        f"{name}_overhead_ms_median": f"{np.median(over):.3f}",
        f"{name}_overhead_ms_p95": f"{np.percentile(over, 95):.3f}",
        f"{name}_scans_per_wall_s": f"{(n - 1) / got['wall']:.1f}" if got["wall"] > 0 else "nan",
        # the whole per-scan wall cost (maps, publishing, reading) beyond the core: the log's speed
        f"{name}_wall_ms_per_scan": f"{got['wall'] * 1e3 / (n - 1):.2f}" if got["wall"] > 0 else "nan",
        f"{name}_wall_overhead_ms_per_scan": (f"{got['wall'] * 1e3 / (n - 1) - np.mean(got['core'][:n]):.2f}"
                                              if got["wall"] > 0 else "nan"),
        f"{name}_status_processed_skipped_dropped": got["status"],
        "host_reference_ms": f"{host_reference_ms():.1f}",
    }
    report(f"slam_node_overhead_{args.playback}", figures,
           [f"grid_slam in slam_log.launch (playback:={args.playback}) on {n} scans of {args.log} ({args.method}); overhead = "
            "~update_time_ms - ~core_time_ms per scan (first scans left out)"])


if __name__ == "__main__":
    main()
