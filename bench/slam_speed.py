#!/usr/bin/env python3
"""SLAM cost per 720-beam scan: in-process, in the grid_slam node, and MRPT's own apps.

in-process: a drive of --scans scans (10 Hz) through the world by the reactive wanderer is recorded with
the simulator on one core, then GridSlam.process is timed per scan on that core for ICP on scans clipped
to 1.2 m (the robot's) and on 12 m scans (the cloud's), and RBPF (the ini's particles) on both. Python
call time (mean, p95) against the C++ core's own last_update_ms; wrapper overhead = (call - core) / core.
node: mapping.launch (+ demo_drive) under its own master; every grid_slam publishes ~update_time_ms (its
whole per-scan callback) and ~core_time_ms (GridSlam.last_update_ms): node overhead = (callback - core) /
core over >= --node-scans scans of robot_slam (1.2 m), also cloud_slam (12 m through the link).
anchor: MRPT's icp-slam and rbpf-slam (25 particles) on the Malaga rawlog of Debian's mrpt-common, headless
(patched copies of the shipped inis); ms per scan from their own per-step timing (log_times.txt).
Usage: python bench/slam_speed.py [--world dead_end.yaml] [--scans 300] [--no-ros] [--no-anchor]
"""
import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _common import pin_to_one_core, report, unpin
from _drive import record_drive
from _launch import measure_under_launch

from offload_nav.core.scan import clip_ranges
from offload_nav.slam.grid_slam import METHODS, GridSlam, SlamConfig

LOCAL_RANGE, CLOUD_RANGE = 1.2, 12.0
WARMUP = 5                     # first scans of each run left out (map origin, first keyframes, caches)
MRPT_CONFIGS = Path("/usr/share/mrpt/config_files")
MRPT_ICP_INI = MRPT_CONFIGS / "icp-slam" / "icp-slam_demo_classic.ini"
MRPT_RBPF_INI = MRPT_CONFIGS / "rbpf-slam" / "gridmapping_optimal_sampling.ini"   # 25 particles, grid map
MRPT_RBPF_PARTICLES = 25


def say(msg: str) -> None:
    print(f"[slam_speed] {msg}", flush=True)


# --- in-process --------------------------------------------------------------------------------------
def time_slam(drive: dict, method: str, max_range: float, particles: int = 0) -> dict:
    lx, ly, lz, lyaw = drive["laser"]
    slam = GridSlam(SlamConfig(method=method, particles=particles, laser_x=lx, laser_y=ly, laser_z=lz,
                               laser_yaw=lyaw))
    rmax = min(max_range, drive["range_max"])
    clipped = [(clip_ranges(r, rmax) if rmax < drive["range_max"] else r, t, odom)
               for r, t, odom, _ in drive["scans"]]
    args = (drive["angle_min"], drive["angle_increment"], drive["range_min"], rmax)
    call, core, keyframe = [], [], []
    for ranges, stamp, odom in clipped:
        t0 = time.perf_counter()
        kf = slam.process(ranges, *args, odom, stamp)
        call.append((time.perf_counter() - t0) * 1e3)
        core.append(slam.last_update_ms)
        keyframe.append(kf)
    call, core, keyframe = (np.array(a[WARMUP:]) for a in (call, core, keyframe))
    return dict(n=len(call), mean=call.mean(), p95=np.percentile(call, 95), core=core.mean(),
                overhead_pct=(call.mean() - core.mean()) / core.mean() * 100.0, keyframes=int(keyframe.sum()),
                kf_core=core[keyframe].mean() if keyframe.any() else float("nan"),
                nonkf_core=core[~keyframe].mean() if (~keyframe).any() else float("nan"))


# --- in the node -------------------------------------------------------------------------------------
LAUNCH = """<launch>
  <include file="$(find offload_nav)/launch/mapping.launch">
    <arg name="world" value="{world}"/>
    <arg name="real_time_factor" value="{rtf}"/>
    <arg name="link" value="on"/>
    <arg name="slam_method" value="{method}"/>
  </include>
  <node pkg="offload_nav" type="demo_drive" name="demo_drive" output="log">
    <param name="duration" value="1000000.0"/>
  </node>
</launch>
"""
INSTANCES = ("robot_slam", "cloud_slam")
CLOUD_GRACE = 15.0


def listen(master_uri: str, n_scans: int, timeout: float, out) -> None:
    """Child process (a fresh rospy per graph): ~update_time_ms / ~core_time_ms of both SLAM nodes."""
    unpin()
    os.environ.update(ROS_MASTER_URI=master_uri, ROS_IP="127.0.0.1")
    import rospy
    from std_msgs.msg import Float64
    rospy.init_node("slam_speed_bench", anonymous=True, disable_signals=True)
    got = {(i, k): [] for i in INSTANCES for k in ("update", "core")}
    for inst in INSTANCES:
        for kind in ("update", "core"):
            rospy.Subscriber(f"/{inst}/{kind}_time_ms", Float64,
                             lambda m, key=(inst, kind): got[key].append(m.data), queue_size=1000)
    need = WARMUP + n_scans
    t0 = time.time()
    first = robot_done = None
    while time.time() - t0 < timeout:
        n_robot = min(len(got["robot_slam", "update"]), len(got["robot_slam", "core"]))
        n_cloud = min(len(got["cloud_slam", "update"]), len(got["cloud_slam", "core"]))
        if first is None and n_robot:
            first = time.time()
            say(f"  robot_slam scans arriving ({first - t0:.0f} s after the master)")
        if robot_done is None and n_robot >= need:
            robot_done = time.time()
        # cloud scans cross the emulated link (delays, losses): at most CLOUD_GRACE s more for them
        if robot_done is not None and (n_cloud >= need or time.time() - robot_done > CLOUD_GRACE):
            break
        time.sleep(0.2)
    rospy.signal_shutdown("done")
    out.put({f"{i}/{k}": list(v) for (i, k), v in got.items()})


def summarize_node(update: list, core: list) -> dict:
    n = min(len(update), len(core))
    u, c = np.array(update[WARMUP:n]), np.array(core[WARMUP:n])
    if len(u) == 0:
        return dict(n=0)
    return dict(n=len(u), mean=u.mean(), p95=np.percentile(u, 95), core=c.mean(),
                overhead_ms=u.mean() - c.mean(), overhead_pct=(u.mean() - c.mean()) / c.mean() * 100.0)


def bench_node(world_file: str, method: str, rtf: float, n_scans: int, timeout: float) -> dict:
    say(f"node ({method}): roslaunch mapping.launch world:={world_file} real_time_factor:={rtf} "
        f"link:=on slam_method:={method} + demo_drive (own master)")

    def watch(output: str) -> None:
        died = re.search(r"\[(robot_slam|cloud_slam)-\d+\] process has died", output)
        if died:
            raise RuntimeError(f"{died.group(1)} died (see the roslaunch output below)")

    got, _ = measure_under_launch(LAUNCH.format(world=world_file, rtf=rtf, method=method), "slam_speed_", listen,
                                  (n_scans, timeout), timeout=timeout + 30, watch=watch, say=say)
    res = {inst: summarize_node(got[f"{inst}/update"], got[f"{inst}/core"]) for inst in INSTANCES}
    if res["robot_slam"]["n"] < n_scans:
        raise RuntimeError(f"robot_slam published {res['robot_slam']['n']} timed scans, wanted {n_scans}")
    return res


# --- anchor: MRPT's own apps -------------------------------------------------------------------------
def patched_ini(src: Path, dst: Path, overrides: dict) -> Path:
    """Copy of an MRPT ini with [MappingApplication] keys replaced (or added) by ``overrides``."""
    lines, section, seen = [], None, set()
    for line in src.read_text(errors="replace").splitlines():
        m = re.match(r"\s*\[([^\]]+)\]", line)
        if m:
            if section == "MappingApplication":
                lines += [f"{k}={v}" for k, v in overrides.items() if k not in seen]
                seen.update(overrides)
            section = m.group(1).strip()
        else:
            m = re.match(r"\s*([A-Za-z0-9_]+)\s*=", line)
            if section == "MappingApplication" and m and m.group(1) in overrides:
                line = f"{m.group(1)}={overrides[m.group(1)]}"
                seen.add(m.group(1))
        lines.append(line)
    if section == "MappingApplication":
        lines += [f"{k}={v}" for k, v in overrides.items() if k not in seen]
    dst.write_text("\n".join(lines) + "\n")
    return dst


def rawlog_of(ini: Path) -> Path:
    m = re.search(r"^\s*rawlog_file\s*=\s*(.+?)\s*$", ini.read_text(errors="replace"), re.M)
    if not m:
        raise RuntimeError(f"{ini} names no rawlog_file")
    p = Path(m.group(1))
    return (p if p.is_absolute() else (ini.parent / p)).resolve()


def run_mrpt_app(app: str, ini: Path, overrides: dict, ms_column: int) -> dict:
    """Runs an MRPT SLAM app headless on its ini's rawlog; its per-step times from log_times.txt."""
    rawlog = rawlog_of(ini)
    if not rawlog.is_file():
        raise FileNotFoundError(f"rawlog {rawlog} (named by {ini})")
    with tempfile.TemporaryDirectory(prefix=f"{app}_") as tmp:
        out_dir = Path(tmp) / "out"
        cfg = patched_ini(ini, Path(tmp) / ini.name, dict(overrides, logOutput_dir=str(out_dir)))
        t0 = time.perf_counter()
        proc = subprocess.run([f"/usr/bin/{app}", str(cfg), str(rawlog)], cwd=tmp, stdin=subprocess.DEVNULL,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=120)
        wall = time.perf_counter() - t0
        text = proc.stdout.decode(errors="replace")
        if proc.returncode != 0:
            raise RuntimeError(f"{app} exited with {proc.returncode}: {text[-1500:]}")
        times = [float(line.split()[ms_column]) for line in (out_dir / "log_times.txt").read_text().splitlines()
                 if line.strip() and not line.startswith("%")]
    m = re.search(r"total time:\s*([0-9.]+)\s*sec", text)
    loop = float(m.group(1)) if m else wall
    return dict(n=len(times), mean=float(np.mean(times)), loop_ms=loop * 1e3 / len(times), wall=wall,
                rawlog=rawlog.name)


def bench_anchor() -> dict:
    apps = {"icp-slam": MRPT_ICP_INI, "rbpf-slam": MRPT_RBPF_INI}
    missing = [str(p) for a, ini in apps.items() for p in (Path("/usr/bin") / a, ini) if not p.exists()]
    missing += sorted({str(rawlog_of(ini)) for ini in apps.values() if ini.is_file() and not rawlog_of(ini).is_file()})
    if missing:
        say(f"anchor skipped: {', '.join(missing)} not found (Debian packages mrpt-apps and mrpt-common; "
            "tools/run_bench.sh installs them)")
        return {}
    common = dict(LOG_FREQUENCY=1000000, SAVE_3D_SCENE="false", SAVE_POSE_LOG="false")
    say(f"anchor: icp-slam {MRPT_ICP_INI.name} (headless)")
    icp = run_mrpt_app("icp-slam", MRPT_ICP_INI, dict(common, SHOW_PROGRESS_3D_REAL_TIME="false",
                                                      SHOW_LASER_SCANS_3D="false"), ms_column=0)
    say(f"  {icp['n']} scans of {icp['rawlog']}: {icp['mean']:.2f} ms/scan (MRPT's timing), "
        f"{icp['loop_ms']:.2f} ms/scan loop wall")
    say(f"anchor: rbpf-slam {MRPT_RBPF_INI.name}, {MRPT_RBPF_PARTICLES} particles (headless)")
    rbpf = run_mrpt_app("rbpf-slam", MRPT_RBPF_INI,
                        dict(common, SHOW_PROGRESS_IN_WINDOW="false", SAVE_MAP_IMAGES="false",
                             GENERATE_LOG_INFO="false", GENERATE_LOG_JOINT_H="false",
                             sampleSize=MRPT_RBPF_PARTICLES), ms_column=1)
    say(f"  {rbpf['n']} scans: {rbpf['mean']:.2f} ms/scan (MRPT's timing), {rbpf['loop_ms']:.2f} ms/scan loop wall")
    return {"icp": icp, "rbpf": rbpf}


# --- main --------------------------------------------------------------------------------------------
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--world", default="dead_end.yaml")
    ap.add_argument("--scans", type=int, default=300, help="scans of the recorded in-process drive")
    ap.add_argument("--node-scans", type=int, default=150, help="timed scans of robot_slam in the node (>= 100)")
    ap.add_argument("--node-rtf", type=float, default=2.0,
                    help="real_time_factor of the node graph (0 = flat out: all nodes then share 2 cores "
                         "with a saturated simulator and callback times include preemption)")
    ap.add_argument("--node-methods", default="icp,rbpf", help="slam_method of each node graph run")
    ap.add_argument("--no-ros", action="store_true")
    ap.add_argument("--no-anchor", action="store_true")
    args = ap.parse_args()
    methods = [m.strip() for m in args.node_methods.split(",") if m.strip()]
    if any(m not in METHODS for m in methods):
        ap.error(f"--node-methods: each of {', '.join(METHODS)}, got {args.node_methods!r}")
    if args.node_scans < 100:
        ap.error("--node-scans: at least 100")
    # SIGTERM (e.g. a killed `make bench`) unwinds like Ctrl-C, so a running graph is still stopped.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + signal.SIGTERM))
    t_start = time.perf_counter()
    core = pin_to_one_core()
    figures, notes = {}, []

    say(f"recording {args.scans} scans (720 beams, 10 Hz) in {args.world} on core {core}")
    drive = record_drive(args.world, args.scans)
    say(f"  {drive['distance']:.1f} m driven, {drive['collisions']} collisions")
    runs = {"icp_local": ("icp", LOCAL_RANGE, 0), "icp_cloud": ("icp", CLOUD_RANGE, 0),
            "rbpf_local": ("rbpf", LOCAL_RANGE, 0), "rbpf_cloud": ("rbpf", CLOUD_RANGE, 0),
            f"rbpf{MRPT_RBPF_PARTICLES}_cloud": ("rbpf", CLOUD_RANGE, MRPT_RBPF_PARTICLES)}
    inproc = {}
    for name, (method, rng, particles) in runs.items():
        r = inproc[name] = time_slam(drive, method, rng, particles)
        say(f"in-process {name} ({rng:g} m{f', {particles} particles' if particles else ''}): "
            f"{r['mean']:.3f} ms mean, {r['p95']:.3f} p95, core {r['core']:.3f} (keyframes {r['keyframes']}/"
            f"{r['n']}: {r['kf_core']:.2f} ms, others {r['nonkf_core']:.2f} ms), wrapper {r['overhead_pct']:+.1f} %")
        figures[f"{name}_ms_mean"] = round(r["mean"], 3)
        figures[f"{name}_ms_p95"] = round(r["p95"], 3)
        figures[f"{name}_core_ms_mean"] = round(r["core"], 3)
        figures[f"{name}_wrapper_overhead_pct"] = round(r["overhead_pct"], 1)
    notes.append(f"in-process: {args.world}, {args.scans} scans of 720 beams at 10 Hz ({drive['distance']:.1f} m), "
                 f"pinned to core {core}; first {WARMUP} scans of each run left out; ms = Python "
                 f"GridSlam.process call, core = C++ last_update_ms; rbpf particles: the ini's (and "
                 f"{MRPT_RBPF_PARTICLES} for the anchor's comparison)")

    node = {}
    if not args.no_ros:
        for method in methods:
            node[method] = bench_node(args.world, method, args.node_rtf, args.node_scans, timeout=90.0)
            for inst, r in node[method].items():
                if not r["n"]:
                    say(f"node {method} {inst}: no timed scans")
                    continue
                say(f"node {method} {inst}: callback {r['mean']:.3f} ms mean ({r['p95']:.3f} p95), core "
                    f"{r['core']:.3f} ms, overhead {r['overhead_ms']:.3f} ms = {r['overhead_pct']:+.1f} % "
                    f"({r['n']} scans)")
                key = f"node_{method}_{'local' if inst == 'robot_slam' else 'cloud'}"
                figures[f"{key}_callback_ms_mean"] = round(r["mean"], 3)
                figures[f"{key}_core_ms_mean"] = round(r["core"], 3)
                figures[f"{key}_overhead_ms"] = round(r["overhead_ms"], 3)
                figures[f"{key}_overhead_pct"] = round(r["overhead_pct"], 1)
        notes.append(f"node: mapping.launch (link on) + demo_drive at real_time_factor {args.node_rtf:g}, all "
                     f"cores; callback = grid_slam ~update_time_ms, core = ~core_time_ms; first {WARMUP} "
                     f"scans left out; robot_slam >= {args.node_scans} scans")

    if not args.no_anchor:
        anchor = bench_anchor()
        if anchor:
            figures["mrpt_icp_slam_app_ms"] = round(anchor["icp"]["mean"], 3)
            figures["mrpt_rbpf_slam_app_ms"] = round(anchor["rbpf"]["mean"], 3)
            notes.append(f"anchor: MRPT {MRPT_ICP_INI.name} / {MRPT_RBPF_INI.name} ({MRPT_RBPF_PARTICLES} "
                         f"particles) on {anchor['icp']['rawlog']} ({anchor['icp']['n']} scans), headless, "
                         f"pinned; ms = mean of the apps' own per-step time (log_times.txt)")
        else:
            notes.append("anchor: skipped (mrpt-apps / mrpt-common not installed)")

    figures["rbpf_ms_local"] = round(inproc["rbpf_local"]["mean"], 3)
    figures["icp_ms_local"] = round(inproc["icp_local"]["mean"], 3)
    figures["icp_ms_cloud"] = round(inproc["icp_cloud"]["mean"], 3)
    figures["rbpf_ms_cloud"] = round(inproc["rbpf_cloud"]["mean"], 3)
    if "icp" in node:
        figures["node_overhead_pct"] = round(node["icp"]["robot_slam"]["overhead_pct"], 1)
    else:
        figures["node_overhead_pct"] = "nan"
        notes.append("node: skipped (--no-ros or icp not in --node-methods)")
    say(f"done in {time.perf_counter() - t_start:.0f} s")
    report("slam_speed", figures, notes)


if __name__ == "__main__":
    main()
