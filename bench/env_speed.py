#!/usr/bin/env python3
"""Speed of the ROS-free training env with everything on, policy inference, and training time.

env: OffloadNavEnv in the dead-end world on one core, episodes of the all-cloud policy (both SLAMs,
the link, the fusion, the planner and DWA all running) and of the heuristic; sim seconds per wall
second and decisions per wall second. Inference: a saved policy file loaded as the offload node
loads it, per decision. Training: the shipped default policy's recorded training time (its
metadata), or, with --train-steps N, a fresh Double DQN run of N steps timed here.
Usage: python bench/env_speed.py [--episodes 3] [--train-steps 0]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

from _common import PKG, pin_to_one_core, report

import numpy as np

from offload_nav.offload import mdp
from offload_nav.offload.baselines import make_policy
from offload_nav.offload.env import make_env

DEFAULT_POLICY = PKG / "models" / "offload_ddqn.pt"


def bench_env(episodes: int):
    env = make_env("OffloadNav-DeadEnd-v0")
    sim_s = wall_s = 0.0
    steps = 0
    per_policy = {}
    for name in ("all-cloud", "heuristic"):
        policy = make_policy(name)
        for ep in range(episodes):
            t0 = time.perf_counter()
            obs, info = env.reset(seed=ep)
            n = 0
            while True:
                obs, r, term, trunc, info = env.step(policy.act(obs, info))
                n += 1
                if term or trunc:
                    break
            dt = time.perf_counter() - t0
            sim_s += env.t
            wall_s += dt
            steps += n
            per_policy.setdefault(name, []).append(env.t / dt)
            print(f"  {name} episode {ep}: {env.t:.0f} sim s in {dt:.2f} s wall ({env.t / dt:.1f}x), "
                  f"{n} decisions, success {info['episode']['success']}", flush=True)
    env.close()
    return sim_s / wall_s, steps / wall_s, {k: float(np.mean(v)) for k, v in per_policy.items()}


def bench_inference(path: str) -> float:
    policy = make_policy(path)
    obs = np.random.default_rng(0).uniform(mdp.STATE_LOW, mdp.STATE_HIGH).astype(np.float32)
    for _ in range(200):
        policy.act(obs)
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(2000):
            policy.act(obs)
        best = min(best, (time.perf_counter() - t0) / 2000 * 1e3)
    return best


def fresh_policy_file(tmp: str) -> str:
    from offload_nav.agents.dqn import DQNAgent
    from offload_nav.agents.policy_io import save_policy
    path = os.path.join(tmp, "untrained.pt")
    save_policy(path, DQNAgent(mdp.STATE_SIZE, 2), observation_names=mdp.STATE_NAMES)
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--episodes", type=int, default=3, help="episodes per policy")
    ap.add_argument("--train-steps", type=int, default=0, help="also time a fresh Double DQN run of this many steps")
    args = ap.parse_args()
    core = pin_to_one_core()
    print(f"env speed on core {core}: dead_end world, 720 beams, both SLAMs, link, fusion, planner + DWA")
    rtf, sps, per_policy = bench_env(args.episodes)
    figures = {f"env_rtf_{k.replace('-', '_')}": round(v, 1) for k, v in per_policy.items()}
    notes = []
    with tempfile.TemporaryDirectory() as tmp:
        policy_file = str(DEFAULT_POLICY) if DEFAULT_POLICY.exists() else fresh_policy_file(tmp)
        if policy_file != str(DEFAULT_POLICY):
            notes.append(f"no shipped policy at {DEFAULT_POLICY}: inference timed on an untrained network")
        inference = bench_inference(policy_file)
        train_minutes = float("nan")
        if args.train_steps > 0:
            t0 = time.perf_counter()
            subprocess.run([sys.executable, str(PKG / "scripts" / "train"), "--algo", "ddqn", "--steps",
                            str(args.train_steps), "--out", os.path.join(tmp, "train"), "--quiet"], check=True)
            train_minutes = (time.perf_counter() - t0) / 60.0
            notes.append(f"train_default_minutes: a fresh {args.train_steps}-step Double DQN run timed here")
        elif DEFAULT_POLICY.exists():
            import torch
            meta = torch.load(DEFAULT_POLICY, weights_only=True)["metadata"]
            train_minutes = float(meta.get("extra", {}).get("train_minutes", float("nan")))
            notes.append(f"train_default_minutes: recorded when {DEFAULT_POLICY.name} was trained "
                         f"({meta.get('extra', {}).get('command', '?')})")
    figures.update(env_rtf=round(rtf, 1), env_steps_per_s=round(sps, 1),
                   policy_inference_ms=round(inference, 4), train_default_minutes=round(train_minutes, 1))
    report("env_speed", figures, notes)


if __name__ == "__main__":
    main()
