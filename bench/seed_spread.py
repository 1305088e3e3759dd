#!/usr/bin/env python3
"""How much one policy's episodes spread over seeds, in the ROS-free env: per world and policy, the
median, min and max episode time (the time to goal when it succeeds) over --seeds seeds, how many
take 10 s or more beyond the median (``slow``), failures and collisions. A mean over 3 seeds (the
evaluation's) hides a bimodal world; this shows it. Found with it: in dead_end, all-cloud and the binary oracle take
60-88 s in 7 of 30 seeds (a wall hidden behind the enclosure's corner is unknown, so the global path
hugs it, and the local planner finds no valid trajectory once it shows; or the path threads a gap in
an edge-on wall into the dead end), while the heuristic and the shipped policy take 43-44 s every time.
Figures: ``<world>_<policy>_{median,min,max}_s``, ``_slow``, ``_failures``, ``_collisions``; the
``true_map`` rows are the reference that plans on the world's exact map (no SLAM, no offloading).
Usage: python bench/seed_spread.py [--seeds 30] [--worlds dead_end office] [--policies all-cloud heuristic]
"""
import argparse
import time

from _common import pin_to_one_core, report

import numpy as np

from offload_nav.core.episode import run_episode
from offload_nav.offload.baselines import make_policy
from offload_nav.offload.env import ENV_IDS, make_env

WORLD_ENVS = {spec["worlds"][0].removesuffix(".yaml"): env_id for env_id, spec in ENV_IDS.items()
              if len(spec["worlds"]) == 1 and len(spec) == 1}


def spread(env_id: str, policy_name: str, seeds: int) -> dict:
    policy = make_policy(policy_name)
    env = make_env(env_id, map_source=policy.map_source)     # true-map: the world's exact grid
    times, failures, collisions = [], 0, 0
    for seed in range(seeds):
        episode = run_episode(env, policy, seed=seed).summary
        times.append(float(episode["sim_time"]))
        failures += not episode["success"]
        collisions += int(episode["collisions"])
    env.close()
    t = np.array(times)
    median = float(np.median(t))
    return {"median_s": round(median, 1), "min_s": round(float(t.min()), 1), "max_s": round(float(t.max()), 1),
            "slow": int(np.count_nonzero(t >= median + 10.0)), "failures": failures, "collisions": collisions}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--worlds", nargs="+", default=["dead_end", "office", "cylinders", "open_room"],
                    choices=sorted(WORLD_ENVS))
    ap.add_argument("--policies", nargs="+", default=["true-map", "all-cloud", "oracle", "heuristic", "offload_ddqn.pt"],
                    help="baseline names or policy files (make_policy's); true-map: the reference on the "
                         "world's exact map")
    args = ap.parse_args()
    core = pin_to_one_core()
    print(f"seed spread on core {core}: {args.seeds} seeds per world and policy", flush=True)
    figures = {}
    for world in args.worlds:
        for name in args.policies:
            t0 = time.perf_counter()
            row = spread(WORLD_ENVS[world], name, args.seeds)
            key = f"{world}_{name.removesuffix('.pt').replace('-', '_')}"
            print(f"  {world} / {name}: {row} ({time.perf_counter() - t0:.0f} s)", flush=True)
            figures.update({f"{key}_{k}": v for k, v in row.items()})
    report("seed_spread", figures, [f"{args.seeds} seeds (0..{args.seeds - 1}) per world and policy; slow: "
                                    "time to goal >= median + 10 s"])


if __name__ == "__main__":
    main()
