#!/usr/bin/env python3
"""A fingerprint of the env's behaviour: a sha256 of each episode's per-step records, for telling whether a
change (a refactoring of the SLAM back-ends, say) left every decision, pose and reward as it was.

Runs OffloadNavEnv episodes (the ROS-free env, both SLAMs in-process) for every world, policy and seed
given, through core.episode.run_episode, and hashes each step's action, reward, true pose, SLAM pose, sim
time and observation (the floats' exact bytes). Two runs agree to the last bit or their digests differ.
Figures: ``<world>_<policy>_seed<N>: <sha256>`` and ``..._steps``; written to bench/results/episode_digest.txt.
Usage: python bench/episode_digest.py [--worlds dead_end office] [--policies all-cloud heuristic] [--seeds 2]
"""
import argparse
import hashlib
import struct
import time

from _common import pin_to_one_core, report

import numpy as np

from offload_nav.core.episode import run_episode
from offload_nav.offload.baselines import make_policy
from offload_nav.offload.env import ENV_IDS, make_env

WORLD_ENVS = {spec["worlds"][0].removesuffix(".yaml"): env_id for env_id, spec in ENV_IDS.items()
              if len(spec["worlds"]) == 1 and len(spec) == 1}


class StepHasher:
    """The env seen by run_episode, hashing what each step returns."""

    def __init__(self, env):
        self.env = env
        self.sha = hashlib.sha256()
        self.steps = 0

    def _floats(self, *values) -> None:
        self.sha.update(struct.pack(f"<{len(values)}d", *map(float, values)))

    def reset(self, **kwargs):
        self.sha, self.steps = hashlib.sha256(), 0
        obs, info = self.env.reset(**kwargs)
        self.sha.update(np.asarray(obs, dtype=np.float64).tobytes())
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        self._floats(info["action"], reward, info["t"], *info["pose"], *info["map_pose"])
        self.sha.update(np.asarray(obs, dtype=np.float64).tobytes())
        self.sha.update(bytes([bool(terminated), bool(truncated)]))
        return obs, reward, terminated, truncated, info

    @property
    def trajectory(self):
        return self.env.trajectory


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--worlds", nargs="+", default=["dead_end", "office"], choices=sorted(WORLD_ENVS))
    ap.add_argument("--policies", nargs="+", default=["all-cloud", "heuristic"],
                    help="baseline names or policy files (make_policy's)")
    ap.add_argument("--seeds", type=int, default=2, help="seeds 0..N-1 per world and policy")
    args = ap.parse_args()
    if args.seeds < 1:
        ap.error("--seeds: at least 1")
    core = pin_to_one_core()
    figures = {}
    for world in args.worlds:
        for name in args.policies:
            env, policy = make_env(WORLD_ENVS[world]), make_policy(name)
            hasher = StepHasher(env)
            for seed in range(args.seeds):
                t0 = time.perf_counter()
                run_episode(hasher, policy, seed=seed)
                key = f"{world}_{name.removesuffix('.pt').replace('-', '_')}_seed{seed}"
                figures[key] = hasher.sha.hexdigest()
                figures[f"{key}_steps"] = hasher.steps
                print(f"  {key}: {hasher.steps} steps ({time.perf_counter() - t0:.0f} s)", flush=True)
            env.close()
    report("episode_digest", figures, [f"sha256 of each episode's per-step action, reward, sim time, true and "
                                       f"SLAM pose and observation; seeds 0..{args.seeds - 1}; core {core}"])


if __name__ == "__main__":
    main()
