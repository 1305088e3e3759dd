#!/usr/bin/env python3
"""Navigation planners' speed on one core: the DWA local planner's cycle and the global planner.

DWA: 20 vx x 20 vth samples (+ the vth = 0 column) forward-simulated over a 1.7 s horizon and scored in
one numpy pass, near a wall (move_base runs it at 20 Hz: a 50 ms budget; target < 5 ms).
Global planner (``astar_ms_400``, though it is a navfn-like Dijkstra potential, vectorised): a 400 x 400 cell
(20 x 20 m at 0.05 m) costmap with walls, corner to corner round them (target < 50 ms), at the default
down-sampling (2: 0.1 m planning cells) and at full resolution. Also: the costmap build (inflation +
footprint configuration space) and a whole Navigator cycle without a new map.
Usage: python bench/planner_speed.py [--repeat 30]
"""
import argparse
import math
import time

import numpy as np

from _common import pin_to_one_core, report

from offload_nav.core.grid import Grid
from offload_nav.nav.costmap import Costmap, CostmapConfig
from offload_nav.nav.dwa import DWAConfig, DWAPlanner
from offload_nav.nav.global_planner import GlobalPlanner, PlannerConfig
from offload_nav.nav.navigator import Navigator


def bench_grid() -> Grid:
    """20 x 20 m, three long walls forcing an S-shaped route, a few boxes; 5 % of it unknown."""
    data = np.zeros((400, 400), dtype=np.int8)
    data[0:320, 130:133] = 100
    data[80:400, 265:268] = 100
    data[200:203, 0:90] = 100
    for r, c in ((60, 60), (300, 200), (150, 330), (350, 60)):
        data[r:r + 20, c:c + 20] = 100
    data[360:400, 300:400] = -1
    return Grid(data, 0.05, 0.0, 0.0)


def best_ms(fn, repeat: int) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(times)), float(min(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=30)
    args = ap.parse_args()
    core = pin_to_one_core()
    grid = bench_grid()
    start, goal = (1.0, 1.0), (19.0, 19.0)
    t0 = time.perf_counter()
    cm = Costmap(grid, CostmapConfig())
    build_ms = (time.perf_counter() - t0) * 1e3
    planner = GlobalPlanner()
    plan = planner.plan(cm, start, goal)
    assert plan.ok, plan.reason
    astar_ms, _ = best_ms(lambda: planner.plan(cm, start, goal), max(5, args.repeat // 3))
    full = GlobalPlanner(PlannerConfig(downsample=1))
    full_plan = full.plan(cm, start, goal)
    assert full_plan.ok
    full_ms, _ = best_ms(lambda: full.plan(cm, start, goal), 3)

    figures = {}
    pose = (6.2, 12.0, 0.3)            # 0.3 m from the first wall's face: many samples collide
    for vmax in (1.0, 2.0):
        cfg = DWAConfig(max_vel_x=vmax, max_vel_trans=vmax, vx_samples=20, vth_samples=20, sim_time=1.7)
        dwa = DWAPlanner(cfg)
        local = planner.plan(cm, pose[:2], goal)
        vel = (0.8 * vmax, 0.2)
        res = dwa.compute(pose, vel, cm, local)
        ms, _ = best_ms(lambda: dwa.compute(pose, vel, cm, local), args.repeat)
        figures[f"dwa_ms_per_cycle_vmax{vmax:g}"] = (round(ms, 2), res.samples.shape[0], res.trajectories.shape[1])

    nav = Navigator(dwa=DWAConfig(max_vel_x=1.0, max_vel_trans=1.0))
    nav.step(grid, (1.0, 1.0, 0.0), (0.0, 0.0), goal, 0.0)
    k = [0]

    def cycle():
        k[0] += 1
        nav.step(grid, (1.0 + 0.01 * k[0], 1.0, 0.0), (0.5, 0.0), None, 0.05 * k[0])
    nav_ms, _ = best_ms(cycle, args.repeat)

    dwa_ms, n_samples, n_steps = figures["dwa_ms_per_cycle_vmax1"]
    report("planner_speed", {
        "costmap_build_ms_400": round(build_ms, 1),
        "astar_full_resolution_ms_400": round(full_ms, 1),
        "dwa_ms_per_cycle_vmax2": figures["dwa_ms_per_cycle_vmax2"][0],
        "navigator_cycle_ms": round(nav_ms, 2),
        "dwa_ms_per_cycle": dwa_ms,
        "astar_ms_400": round(astar_ms, 1),
    }, [f"pinned to core {core}; medians of {args.repeat} runs",
        f"DWA: {n_samples} samples x {n_steps} poses (max_vel_x 1.0, sim_time 1.7 s; vmax 2.0 has "
        f"{figures['dwa_ms_per_cycle_vmax2'][2]} poses), next to a wall; target < 5 ms",
        f"global planner: 400 x 400 costmap at 0.05 m, route {plan.length:.1f} m at the default downsample 2 "
        f"(0.1 m cells; full resolution: {full_plan.length:.1f} m); target < 50 ms",
        "costmap build: inflation of the whole map (the footprint configuration space is built lazily "
        "for a window around the robot); navigator cycle: a step without a new map (one DWA evaluation)"])


if __name__ == "__main__":
    main()
