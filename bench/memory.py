#!/usr/bin/env python3
"""Memory over a 30-minute simulated run: RSS at the start and the end, minus the maps' own growth.

In-process, on the core components the nodes and the env run: JackalSim (``--beams`` at ``--scan-rate``,
``--update-rate`` steps) wandering through ``--world`` (forward until something is within 0.9 m
ahead, then turning), robot SLAM (ICP) on every scan clipped to 1.2 m, cloud SLAM (ICP) on every
12 m scan (all-cloud), and the fusion of both maps every second (as map_fusion). ``--sim-seconds``
(1800) of sim time. RSS (/proc/self/statm) and the maps' sizes are sampled every ``--sample-period``
sim seconds; the start is taken after ``--warmup`` sim seconds (first keyframes, allocator warm-up).

The maps' own bytes: both SLAM grids (MRPT 8-bit cells) and the Python copies the loop holds (the
two grid snapshots and the fused grid, int8): 1 byte per cell each. ``growth_beyond_map`` is RSS
growth minus their growth. ``keyframes_*`` counts the keyframes the SLAMs inserted meanwhile: the
cloud's keep their thinned points and normals (what later scans are matched against, revisits included),
the robot's 1.2 m ones keep nothing once rendered (their scans are never matched);
``growth_beyond_map_kb_per_keyframe`` is what a keyframe costs.
``--env-resets N`` also runs N short OffloadNavEnv episodes (reset + 10 decisions) of the four-world
mixture and reports the RSS growth across them, after one episode in each world (the env keeps one
simulator per world, a pybullet world of ~27 MB each, built on first use); each reset frees the SLAM
maps and keyframes.
Usage: python bench/memory.py [--sim-seconds 1800] [--world office.yaml] [--env-resets 30]
"""
import argparse
import time

from _common import pin_to_one_core, report

from offload_nav.core.paths import resolve
from offload_nav.nav.fusion import fuse
from offload_nav.offload.baselines import make_policy
from offload_nav.offload.env import make_env
from offload_nav.offload.graph import slam_grid
from offload_nav.sim.jackal_sim import JackalSim, SimConfig
from support.proc_memory import rss_bytes
from offload_nav.core.scan import clip_ranges, front_clearance
from offload_nav.nav.wander import wander_command
from offload_nav.slam.grid_slam import GridSlam, SlamConfig
from offload_nav.world import load_world

LOCAL_RANGE, CLOUD_RANGE = 1.2, 12.0


def say(msg: str) -> None:
    print(f"[memory] {msg}", flush=True)


def core_run(world_file: str, sim_seconds: float, beams: int, scan_rate: float, update_rate: float,
             warmup: float, sample_period: float, speed: float = 0.8, verbose: bool = True) -> dict:
    sim = JackalSim(load_world(resolve(world_file, "worlds")),
                    SimConfig(beams=beams, scan_rate=scan_rate, update_rate=update_rate))
    lx, ly, lz, lyaw = sim.laser_offset
    cfg = SlamConfig(laser_x=lx, laser_y=ly, laser_z=lz, laser_yaw=lyaw)
    robot, cloud = GridSlam(cfg), GridSlam(cfg)
    angles = sim.lidar.angles
    amin, inc = float(angles[0]), float(angles[1] - angles[0])
    grids = {}
    samples = []
    next_fuse, next_sample = 1.0, warmup
    t0 = time.perf_counter()
    scans = 0
    while sim.time < sim_seconds + warmup - 1e-9:
        res = sim.step()
        if res.scan is not None:
            scans += 1
            o = sim.odometry
            odom = (o.x, o.y, o.yaw)
            sim.command(*wander_command(front_clearance(res.scan, angles), speed=speed))
            robot.process(clip_ranges(res.scan, LOCAL_RANGE), amin, inc, sim.lidar.range_min, LOCAL_RANGE, odom,
                          sim.time)
            cloud.process(clip_ranges(res.scan, CLOUD_RANGE), amin, inc, sim.lidar.range_min, CLOUD_RANGE, odom,
                          sim.time)
        if sim.time >= next_fuse - 1e-9:           # map_fusion: both snapshots, fused, every second
            next_fuse += 1.0
            grids["robot"], grids["cloud"] = slam_grid(robot), slam_grid(cloud)
            grids["fused"] = fuse(grids["robot"], grids["cloud"])
        if sim.time >= next_sample - 1e-9:
            next_sample += sample_period
            cells = {k: int(g.data.size) for k, g in grids.items()}
            s = dict(t=sim.time, wall=time.perf_counter() - t0, rss=rss_bytes(trim=True), cells=cells,
                     map_bytes=2 * (cells.get("robot", 0) + cells.get("cloud", 0)) + cells.get("fused", 0),
                     keyframes=(robot.n_keyframes, cloud.n_keyframes), pose=sim.pose, collisions=sim.collisions,
                     distance=sim.distance_travelled)
            samples.append(s)
            if verbose:
                say(f"t {s['t']:6.0f} s  wall {s['wall']:6.1f} s  rss {s['rss'] / 1e6:7.1f} MB  cells robot "
                    f"{cells.get('robot', 0)} cloud {cells.get('cloud', 0)} fused {cells.get('fused', 0)}  keyframes "
                    f"{s['keyframes'][0]} / {s['keyframes'][1]}  at ({s['pose'][0]:.1f}, {s['pose'][1]:.1f})")
    sim.close()
    return dict(samples=samples, scans=scans, wall=time.perf_counter() - t0)


def slope(samples, key):
    t = [s["t"] for s in samples]
    y = [key(s) for s in samples]
    if len(t) < 3:
        return float("nan")
    tm, ym = sum(t) / len(t), sum(y) / len(y)
    den = sum((a - tm) ** 2 for a in t)
    return sum((a - tm) * (b - ym) for a, b in zip(t, y)) / den if den else float("nan")


def summarize(run: dict) -> dict:
    s0, s1 = run["samples"][0], run["samples"][-1]
    growth = s1["rss"] - s0["rss"]
    map_growth = s1["map_bytes"] - s0["map_bytes"]
    beyond = growth - map_growth
    kf = (s1["keyframes"][0] - s0["keyframes"][0]) + (s1["keyframes"][1] - s0["keyframes"][1])
    half = [s for s in run["samples"] if s["t"] >= (s0["t"] + s1["t"]) / 2.0]
    return {
        "sim_s": round(s1["t"] - s0["t"], 1),
        "wall_s": round(run["wall"], 1),
        "scans": run["scans"],
        "distance_m": round(s1["distance"], 1),
        "collisions": s1["collisions"],
        "rss_mb_start": round(s0["rss"] / 1e6, 1),
        "rss_mb_end": round(s1["rss"] / 1e6, 1),
        "rss_growth_mb": round(growth / 1e6, 1),
        "map_cells_robot_start": s0["cells"].get("robot", 0), "map_cells_robot_end": s1["cells"].get("robot", 0),
        "map_cells_cloud_start": s0["cells"].get("cloud", 0), "map_cells_cloud_end": s1["cells"].get("cloud", 0),
        "map_cells_fused_end": s1["cells"].get("fused", 0),
        "map_bytes_start_mb": round(s0["map_bytes"] / 1e6, 2),
        "map_bytes_end_mb": round(s1["map_bytes"] / 1e6, 2),
        "map_growth_mb": round(map_growth / 1e6, 2),
        "growth_beyond_map_mb": round(beyond / 1e6, 1),
        "keyframes_robot": s1["keyframes"][0] - s0["keyframes"][0],
        "keyframes_cloud": s1["keyframes"][1] - s0["keyframes"][1],
        "growth_beyond_map_kb_per_keyframe": round(beyond / 1e3 / max(1, kf), 1),
        "growth_beyond_map_mb_per_sim_min_second_half": round(
            slope(half, lambda s: s["rss"] - s["map_bytes"]) * 60 / 1e6, 2),
        "keyframes_per_sim_min_second_half": round(slope(half, lambda s: sum(s["keyframes"])) * 60, 1),
    }


def env_resets(n: int, steps: int = 10) -> dict:
    env = make_env("OffloadNav-Mixed-v0")
    policy = make_policy("all-cloud")

    def episode(seed, options=None):
        obs, info = env.reset(seed=seed, options=options)
        for _ in range(steps):
            obs, r, term, trunc, info = env.step(policy.act(obs, info))
            if term or trunc:
                break

    worlds = len(env.worlds)
    for i in range(worlds):        # every world's simulator built (a pybullet world each), allocators warm
        episode(i, {"world_index": i})
    r0, t0 = rss_bytes(trim=True), time.perf_counter()
    for seed in range(worlds, worlds + n):
        episode(seed)
    r1 = rss_bytes(trim=True)
    env.close()
    return {"env_resets": n, "env_reset_rss_mb_start": round(r0 / 1e6, 1), "env_reset_rss_mb_end": round(r1 / 1e6, 1),
            "env_reset_growth_mb": round((r1 - r0) / 1e6, 1), "env_reset_wall_s": round(time.perf_counter() - t0, 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--world", default="office.yaml")
    ap.add_argument("--sim-seconds", type=float, default=1800.0)
    ap.add_argument("--beams", type=int, default=1440)
    ap.add_argument("--scan-rate", type=float, default=40.0)
    ap.add_argument("--update-rate", type=float, default=200.0)
    ap.add_argument("--warmup", type=float, default=10.0, help="sim seconds before the start sample")
    ap.add_argument("--sample-period", type=float, default=60.0)
    ap.add_argument("--env-resets", type=int, default=30, help="short OffloadNavEnv episodes; 0 skips")
    args = ap.parse_args()
    core = pin_to_one_core()
    say(f"{args.sim_seconds:g} sim s in {args.world}, {args.beams} beams at {args.scan_rate:g} Hz, pinned to core {core}")
    figures = summarize(core_run(args.world, args.sim_seconds, args.beams, args.scan_rate, args.update_rate,
                                 args.warmup, args.sample_period))
    if args.env_resets > 0:
        say(f"{args.env_resets} OffloadNavEnv episodes (reset + 10 decisions)")
        figures.update(env_resets(args.env_resets))
    report("memory", figures, [
        f"in-process core components: JackalSim ({args.beams} beams at {args.scan_rate:g} Hz, {args.update_rate:g} Hz "
        f"steps) wandering in {args.world}, ICP robot SLAM (1.2 m) and cloud SLAM (12 m) on every scan, fusion every "
        f"1 s; start sample after {args.warmup:g} sim s; pinned to core {core}; RSS after malloc_trim",
        "map bytes: both SLAM grids (MRPT, 1 B/cell) + the loop's snapshots of both and the fused grid (int8); "
        "growth_beyond_map = RSS growth - map growth",
        "keyframes_*: keyframes the SLAMs inserted meanwhile (the cloud's keep their thinned points and "
        "normals to be matched against; the robot's 1.2 m ones keep nothing once rendered)",
        "env_reset_*: RSS across --env-resets OffloadNavEnv episodes of OffloadNav-Mixed-v0 (all-cloud, 10 decisions each)"])


if __name__ == "__main__":
    main()
