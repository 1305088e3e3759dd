#!/usr/bin/env python3
"""Does more map information make the robot faster? true-map, all-cloud, heuristic and all-robot over
--seeds seeds on every shipped world and on generated worlds (worldgen's four families), in the
ROS-free env. true-map plans on the world's exact grid (no SLAM, no offloading): the time any map
could give. An episode's time is its time to goal when it succeeds, else its sim time.

Figures (targets in brackets):
  allcloud_over_truemap_median   worst world's all-cloud median time / true-map median time  [<= 1.15]
  allcloud_over_truemap_p90      worst world's all-cloud 90th percentile / true-map median   [<= 1.35]
  allcloud_slower_than_heuristic_worlds  worlds where all-cloud's median is over the heuristic's
                                 by more than 5 %                                            [0]
  allcloud_success               all-cloud's success rate on the generated worlds            [>= 0.99]
  dwa_stall_s_max                the longest "no valid trajectory" spell of any episode, s   [<= 3]
  dead_end_spread                dead_end's slowest all-cloud seed over its median           [<= 1.2]
and per world ``<world>_<policy>_{median_s,p90_s,success}`` and ``<world>_allcloud_over_truemap``.
Usage: python bench/information_value.py [--seeds 30] [--generated 5] [--workers 2]
       (--generated N: N seeds of each family, 4 N worlds)
"""
import argparse
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from _common import report

POLICIES = ("true-map", "all-cloud", "heuristic", "all-robot")
SHIPPED = ("dead_end.yaml", "office.yaml", "open_room.yaml", "cylinders.yaml", "out_of_range.yaml")


def generated_worlds(per_family: int, first_seed: int, folder: str) -> list[str]:
    from offload_nav.world.generate import FAMILIES, generated, write_world
    return [write_world(os.path.join(folder, f"{family}_{seed}.yaml"), generated(family, seed))
            for family in FAMILIES for seed in range(first_seed, first_seed + per_family)]


def play(job: tuple) -> dict:
    """One (world, policy) over the seeds: each episode's time, success and longest DWA stall."""
    world, policy_name, seeds = job
    from offload_nav.core.episode import run_episode
    from offload_nav.offload.baselines import make_policy
    from offload_nav.offload.evaluation import make_eval_env
    policy = make_policy(policy_name)
    env = make_eval_env(world, 0.0, map_source=policy.map_source, diagnostics=False)
    times, successes, stalls = [], [], []
    try:
        for seed in range(seeds):
            ep = run_episode(env, policy, seed).summary
            ok = bool(ep["success"])
            times.append(float(ep["time_to_goal"] if ok and ep["time_to_goal"] is not None else ep["sim_time"]))
            successes.append(ok)
            stalls.append(env.graph.longest_stall)
    finally:
        env.close()
    return {"world": world, "policy": policy_name, "times": times, "successes": successes, "stalls": stalls}


def name_of(world: str) -> str:
    return os.path.basename(world).removesuffix(".yaml")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=30, help="episodes per world and policy (seeds 0..N-1)")
    ap.add_argument("--generated", type=int, default=5, help="generated worlds per family (4 families)")
    ap.add_argument("--first-world-seed", type=int, default=1000,
                    help="worldgen seed of each family's first world (the tests use 0..3)")
    ap.add_argument("--workers", type=int, default=2, help="processes playing (world, policy) jobs")
    args = ap.parse_args()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="information_value_") as folder:
        worlds = list(SHIPPED) + generated_worlds(args.generated, args.first_world_seed, folder)
        jobs = [(w, p, args.seeds) for w in worlds for p in POLICIES]
        print(f"information value: {len(worlds)} worlds x {len(POLICIES)} policies x {args.seeds} seeds "
              f"on {args.workers} workers", flush=True)
        results = {}
        with ProcessPoolExecutor(args.workers) as pool:
            for r in pool.map(play, jobs):
                results[(r["world"], r["policy"])] = r
                print(f"  {name_of(r['world'])} / {r['policy']}: median {np.median(r['times']):.1f} s, "
                      f"success {np.mean(r['successes']):.2f}, longest stall {max(r['stalls']):.1f} s "
                      f"({time.perf_counter() - t0:.0f} s)", flush=True)
    figures, over_median, over_p90, slower = {}, [], [], []
    for w in worlds:
        n = name_of(w)
        med = {p: float(np.median(results[(w, p)]["times"])) for p in POLICIES}
        for p in POLICIES:
            r = results[(w, p)]
            key = f"{n}_{p.replace('-', '')}"
            figures[f"{key}_median_s"] = round(med[p], 2)
            figures[f"{key}_p90_s"] = round(float(np.percentile(r["times"], 90)), 2)
            figures[f"{key}_success"] = round(float(np.mean(r["successes"])), 3)
        cloud = results[(w, "all-cloud")]["times"]
        over_median.append(med["all-cloud"] / med["true-map"])
        over_p90.append(float(np.percentile(cloud, 90)) / med["true-map"])
        figures[f"{n}_allcloud_over_truemap"] = round(over_median[-1], 3)
        slower.append(med["all-cloud"] > 1.05 * med["heuristic"])
    generated_cloud = [s for w in worlds[len(SHIPPED):] for s in results[(w, "all-cloud")]["successes"]]
    dead_end = results[("dead_end.yaml", "all-cloud")]["times"]
    figures.update({
        "allcloud_over_truemap_median": round(max(over_median), 3),
        "allcloud_over_truemap_p90": round(max(over_p90), 3),
        "allcloud_over_truemap_worst_world": name_of(worlds[int(np.argmax(over_median))]),
        "allcloud_slower_than_heuristic_worlds": int(sum(slower)),
        "allcloud_success": round(float(np.mean(generated_cloud)), 3) if generated_cloud else float("nan"),
        "dwa_stall_s_max": round(max(max(r["stalls"]) for r in results.values()), 2),
        "dead_end_spread": round(max(dead_end) / float(np.median(dead_end)), 3),
    })
    report("information_value", figures,
           [f"{len(worlds)} worlds ({len(SHIPPED)} shipped, {len(worlds) - len(SHIPPED)} generated from seed "
            f"{args.first_world_seed}), {args.seeds} seeds each, policies {', '.join(POLICIES)}; "
            f"{time.perf_counter() - t0:.0f} s wall on {args.workers} workers"])


if __name__ == "__main__":
    main()
