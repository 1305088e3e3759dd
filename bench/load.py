#!/usr/bin/env python3
"""The ROS graph under load: 40 Hz scans of 1440 beams through sim, clippers, both SLAMs,
the link and the fusion, with CPU and memory per node.

mapping.launch (link on) under its own master on a free port, jackal_sim at ``--scan-rate`` x
``--beams`` (``--update-rate`` steps, a multiple of the scan rate), the robot wandering (forward until
the scan shows something within 0.9 m ahead, then turning) at real_time_factor ``--rtf``. After
``--warmup`` wall seconds, a window of ``--seconds`` wall seconds is measured by a listener that
counts messages without deserializing them (rospy.AnyMsg):

* rates, Hz of sim time: ``scan`` (the simulator), ``scan_local`` / ``scan_cloud`` (the clippers),
  ``cloud/scan`` (after the link), ``robot_slam/pose`` / ``cloud_slam/pose`` (one per scan each SLAM
  processed), the maps (``robot_slam/map``, ``cloud_slam/map``, ``cloud_map``, ``map``);
* scans lost per stage: clippers (scan in - scan out), link (``link_state.messages_dropped``), SLAM
  skipped (busy: ``~scans_skipped``) and dropped (``~scans_dropped``);
* CPU % of one core per node (utime + stime from /proc over the window) and RSS per node at the
  window's start and end, with the maps' sizes (cells, from ``map_metadata``): growth minus the maps'
  own growth (an estimate of the bytes a node holds per map cell, see MAP_BYTES_PER_CELL).

``rtf`` is sim seconds per wall second over the window: below the requested factor means the
simulator itself could not keep up. The in-process 30-minute memory run is bench/memory.py.
Usage: python bench/load.py [--seconds 120] [--beams 1440] [--scan-rate 40] [--cloud-method icp]
"""
import argparse
import os
import time
from pathlib import Path

from _common import report, unpin
from _launch import measure_under_launch

from support.proc_memory import rss_bytes

LAUNCH = """<launch>
  <include file="$(find offload_nav)/launch/mapping.launch">
    <arg name="world" value="{world}"/>
    <arg name="real_time_factor" value="{rtf}"/>
    <arg name="link" value="on"/>
    <arg name="slam_method" value="{method}"/>
    <arg name="cloud_slam_method" value="{cloud_method}"/>
  </include>
  <param name="jackal_sim/scan_rate" value="{scan_rate}"/>
  <param name="jackal_sim/beams" value="{beams}"/>
  <param name="jackal_sim/update_rate" value="{update_rate}"/>
</launch>
"""
NODES = ("jackal_sim", "scan_clipper_local", "scan_clipper_cloud", "robot_slam", "cloud_slam", "cloud_link",
         "map_fusion")
COUNTED = ("scan", "scan_local", "scan_cloud", "cloud/scan", "robot_slam/pose", "cloud_slam/pose",
           "robot_slam/map", "cloud_slam/map", "cloud_map", "map", "odom")
MAPS = {"robot_slam": "robot_slam/map_metadata", "cloud_slam": "cloud_slam/map_metadata", "map_fusion": "map_metadata",
        "cloud_link": "cloud_slam/map_metadata"}
# What a node holds per cell of its map, bytes: grid_slam: MRPT's 8-bit cell + the last map message
# kept for ~dynamic_map (a Python list: an 8-byte pointer per cell); map_fusion: the two input grids
# (int8) + the fused grid (int8) + its message's list; cloud_link: the last cloud map message.
MAP_BYTES_PER_CELL = {"robot_slam": 9, "cloud_slam": 9, "map_fusion": 11, "cloud_link": 9}
SAMPLE_PERIOD = 10.0          # wall seconds between RSS samples
TICK = os.sysconf("SC_CLK_TCK")


def say(msg: str) -> None:
    print(f"[load] {msg}", flush=True)


def proc_sample(pid: int) -> dict:
    stat = Path(f"/proc/{pid}/stat").read_text()
    fields = stat[stat.rindex(")") + 2:].split()
    cpu_s = (int(fields[11]) + int(fields[12])) / TICK          # utime + stime
    return dict(cpu_s=cpu_s, rss=rss_bytes(pid))


def listen(master_uri: str, warmup: float, seconds: float, out) -> None:
    """Child process (a fresh rospy per graph): drives the robot and measures the window."""
    unpin()
    os.environ.update(ROS_MASTER_URI=master_uri, ROS_IP="127.0.0.1")
    import xmlrpc.client

    import numpy as np
    import rosgraph
    import rosnode
    import rospy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import MapMetaData
    from rosgraph_msgs.msg import Clock
    from rospy.numpy_msg import numpy_msg
    from sensor_msgs.msg import LaserScan
    from std_msgs.msg import UInt64

    from offload_nav.core.scan import front_clearance
    from offload_nav.msg import LinkState
    from offload_nav.nav.wander import wander_command

    rospy.init_node("load_bench", anonymous=True, disable_signals=True)
    counts = {t: 0 for t in COUNTED}
    latest = {}

    def count(_msg, topic):
        counts[topic] += 1

    subs = [rospy.Subscriber("/" + t, rospy.AnyMsg, count, callback_args=t, queue_size=1000) for t in COUNTED
            if t != "scan"]
    cmd = rospy.Publisher("/cmd_vel", Twist, queue_size=1)
    angles = {}

    def on_scan(msg):
        counts["scan"] += 1
        if len(angles) == 0 or angles["n"] != len(msg.ranges):
            angles.update(n=len(msg.ranges), a=msg.angle_min + msg.angle_increment * np.arange(len(msg.ranges)))
        v, w = wander_command(front_clearance(np.asarray(msg.ranges), angles["a"]), speed=0.6)
        t = Twist()
        t.linear.x, t.angular.z = v, w
        try:
            cmd.publish(t)
        except rospy.ROSException:      # shutting down
            pass

    subs.append(rospy.Subscriber("/scan", numpy_msg(LaserScan), on_scan, queue_size=1, buff_size=2 ** 24))
    subs.append(rospy.Subscriber("/clock", Clock, lambda m: latest.__setitem__("t", m.clock.to_sec()),
                                 queue_size=1))
    subs.append(rospy.Subscriber("/link_state", LinkState, lambda m: latest.__setitem__("link", m), queue_size=5))
    for inst in ("robot_slam", "cloud_slam"):
        for kind in ("skipped", "dropped"):
            subs.append(rospy.Subscriber(f"/{inst}/scans_{kind}", UInt64,
                                         lambda m, k=f"{inst}_{kind}": latest.__setitem__(k, m.data), queue_size=5))
    for node, topic in MAPS.items():
        if node != "cloud_link":
            subs.append(rospy.Subscriber("/" + topic, MapMetaData,
                                         lambda m, n=node: latest.__setitem__(f"cells_{n}", m.width * m.height),
                                         queue_size=5))
    master = rosgraph.Master("/load_bench")

    def pid_of(node):
        uri = rosnode.get_api_uri(master, "/" + node)
        return xmlrpc.client.ServerProxy(uri).getPid("/load_bench")[2]

    deadline = time.time() + warmup + 60
    while time.time() < deadline and not all(k in latest for k in ("t", "cells_robot_slam", "cells_cloud_slam")):
        time.sleep(0.2)
    time.sleep(max(0.0, warmup - 5.0))
    pids = {n: pid_of(n) for n in NODES}

    def snapshot():
        procs = {n: proc_sample(p) for n, p in pids.items()}
        link = latest.get("link")
        s = dict(wall=time.time(), sim=latest.get("t", 0.0), counts=dict(counts), procs=procs,
                 link_dropped=link.messages_dropped if link is not None else 0,
                 **{k: v for k, v in latest.items() if k not in ("t", "link")})
        s["cells_cloud_link"] = s.get("cells_cloud_slam", 0)
        return s

    samples = [snapshot()]
    end = samples[0]["wall"] + seconds
    while time.time() < end - 1e-3:
        time.sleep(min(SAMPLE_PERIOD, max(0.0, end - time.time())))
        samples.append(snapshot())
    alive = {n: os.path.exists(f"/proc/{p}") for n, p in pids.items()}
    rospy.signal_shutdown("done")
    out.put(dict(samples=samples, alive=alive))


def beyond_map(sample: dict, node: str) -> float:
    """RSS of ``node`` minus its maps' own bytes, in a sample."""
    return sample["procs"][node]["rss"] - sample.get(f"cells_{node}", 0) * MAP_BYTES_PER_CELL.get(node, 0)


def slope_second_half(samples: list, node: str) -> float:
    """Least-squares growth of RSS beyond the map over the window's second half, bytes per sim second
    (the first half holds the allocators' warm-up and the map's first growth)."""
    half = [s for s in samples if s["sim"] >= (samples[0]["sim"] + samples[-1]["sim"]) / 2.0]
    if len(half) < 3:
        return float("nan")
    t = [s["sim"] for s in half]
    y = [beyond_map(s, node) for s in half]
    tm, ym = sum(t) / len(t), sum(y) / len(y)
    den = sum((a - tm) ** 2 for a in t)
    return sum((a - tm) * (b - ym) for a, b in zip(t, y)) / den if den > 0 else float("nan")


def analyse(samples: list, alive: dict) -> dict:
    first, last = samples[0], samples[-1]
    dsim, dwall = last["sim"] - first["sim"], last["wall"] - first["wall"]
    d = {t: last["counts"][t] - first["counts"][t] for t in COUNTED}
    f = {"rtf": round(dsim / dwall, 2), "window_sim_s": round(dsim, 1)}
    for t in COUNTED:
        f["hz_" + t.replace("/", "_")] = round(d[t] / dsim, 2)
    f["clipper_local_lost"] = d["scan"] - d["scan_local"]
    f["clipper_cloud_lost"] = d["scan"] - d["scan_cloud"]
    f["link_dropped"] = last["link_dropped"] - first["link_dropped"]
    for inst, inp in (("robot_slam", "scan_local"), ("cloud_slam", "cloud/scan")):
        skipped = last.get(f"{inst}_skipped", 0) - first.get(f"{inst}_skipped", 0)
        dropped = last.get(f"{inst}_dropped", 0) - first.get(f"{inst}_dropped", 0)
        f[f"{inst}_processed"] = d[f"{inst}/pose"]
        f[f"{inst}_skipped"] = skipped
        f[f"{inst}_dropped"] = dropped
        f[f"{inst}_skipped_pct"] = round(100.0 * skipped / max(1, d[inp]), 1)
    for n in NODES:
        a, b = first["procs"][n], last["procs"][n]
        f[f"cpu_pct_{n}"] = round(100.0 * (b["cpu_s"] - a["cpu_s"]) / dwall, 1)
    f["cpu_pct_total"] = round(sum(f[f"cpu_pct_{n}"] for n in NODES), 1)
    for n in NODES:
        a, b = first["procs"][n]["rss"], last["procs"][n]["rss"]
        f[f"rss_mb_{n}_start"] = round(a / 1e6, 1)
        f[f"rss_mb_{n}_end"] = round(b / 1e6, 1)
        growth = b - a
        if n in MAP_BYTES_PER_CELL:
            cells0, cells1 = first.get(f"cells_{n}", 0), last.get(f"cells_{n}", 0)
            f[f"map_cells_{n}_start"], f[f"map_cells_{n}_end"] = cells0, cells1
            growth -= (cells1 - cells0) * MAP_BYTES_PER_CELL[n]
            f[f"rss_growth_beyond_map_mb_{n}"] = round(growth / 1e6, 2)
            f[f"rss_growth_beyond_map_kb_per_sim_s_{n}"] = round(growth / 1e3 / dsim, 1)
        else:
            f[f"rss_growth_mb_{n}"] = round(growth / 1e6, 2)
        f[f"rss_slope_second_half_kb_per_sim_s_{n}"] = round(slope_second_half(samples, n) / 1e3, 1)
    f["nodes_died"] = sum(not v for v in alive.values())
    return f


def bench(args) -> dict:
    say(f"roslaunch mapping.launch world:={args.world} link:=on real_time_factor:={args.rtf} (own master), "
        f"{args.beams} beams at {args.scan_rate:g} Hz ({args.update_rate:g} Hz steps); window {args.seconds:g} s")
    # fork, not spawn: a spawned child gets this process' sys.path, where catkin's devel __init__ put the
    # source tree first, and would import offload_nav without its generated messages (offload_nav.msg).
    # This process never initialises rospy, so the forked listener gets a fresh one.
    got, output = measure_under_launch(
        LAUNCH.format(world=args.world, rtf=args.rtf, method=args.method, cloud_method=args.cloud_method,
                      scan_rate=args.scan_rate, beams=args.beams, update_rate=args.update_rate), "load_bench_",
        listen, (args.warmup, args.seconds), timeout=args.warmup + args.seconds + 120, start_method="fork", say=say)
    died = [ln for ln in output.splitlines() if "process has died" in ln]
    f = analyse(got["samples"], got["alive"])
    f["nodes_died"] = max(f["nodes_died"], len(died))
    return f


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--world", default="office.yaml")
    ap.add_argument("--beams", type=int, default=1440)
    ap.add_argument("--scan-rate", type=float, default=40.0)
    ap.add_argument("--update-rate", type=float, default=200.0, help="sim steps per s (a multiple of the scan rate)")
    ap.add_argument("--rtf", type=float, default=1.0)
    ap.add_argument("--method", default="icp", help="robot_slam back-end")
    ap.add_argument("--cloud-method", default="icp", help="cloud_slam back-end")
    ap.add_argument("--warmup", type=float, default=15.0, help="wall seconds before the window")
    ap.add_argument("--seconds", type=float, default=120.0, help="wall seconds measured")
    ap.add_argument("--name", default="load", help="results file bench/results/<name>.txt")
    args = ap.parse_args()
    figures = bench(args)
    report(args.name, figures, [
        f"mapping.launch link:=on, world {args.world}, {args.beams} beams at {args.scan_rate:g} Hz "
        f"({args.update_rate:g} Hz sim steps), real_time_factor {args.rtf:g}, robot_slam {args.method}, "
        f"cloud_slam {args.cloud_method}, the robot wandering; window {args.seconds:g} wall s after "
        f"{args.warmup:g} s warm-up; all cores (2), shared with whatever else ran",
        "hz_*: messages per sim second; *_pose = scans that SLAM processed; cpu_pct = % of one core over the window",
        "rss_growth_beyond_map: RSS end - start minus (map cells end - start) x bytes a node holds per cell "
        f"({MAP_BYTES_PER_CELL}); rss_slope_second_half: its least-squares slope over the window's second "
        f"half (RSS sampled every {SAMPLE_PERIOD:g} s), past the allocators' warm-up"])


if __name__ == "__main__":
    main()
