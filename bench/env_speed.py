#!/usr/bin/env python3
"""Speed of the ROS-free training env with everything on, policy inference, and training time.

env: OffloadNavEnv in the dead-end world on one core, episodes of the all-cloud policy (both SLAMs,
the link, the fusion, the planner and DWA all running) and of the heuristic; sim seconds per wall
second and decisions per wall second.
env_rtf_cpu: the same per CPU second of the process instead of per wall second (time stolen by other
processes or a hypervisor left out: steadier between runs).
Components: every component's entry points are timed during the same episodes (wall seconds inside
them, in a second pass over the same episodes), and ``env_rtf_<component>_off`` is that pass's
real-time factor with the component's time left out: sim seconds / (wall seconds - its seconds). It says what each part costs; leaving a part
out for real (no lidar, no SLAM) would not be the same episode. ``share_<component>`` is its fraction
of the wall time.
Host speed: ``host_ref_ms``, a fixed workload none of our code is in (:func:`_common.host_reference_ms`),
timed before, between and after the two passes (the median; ``host_ref_spread`` is max / min, a phase
change of the host mid-run shows there). ``env_sim_s_per_host_ref`` = env_rtf x host_ref_ms / 1000, the sim
seconds the env runs in one reference workload's time: a shared host's CPU speed can swing about 2x
within an hour, which moves env_rtf and host_ref_ms in opposite directions and leaves this product steadier.
Inference: a saved policy file loaded as the offload node loads it, per decision. Training: the
shipped default policy's recorded training time (its metadata), or, with --train-steps N, a fresh
Double DQN run of N steps timed here.
Usage: python bench/env_speed.py [--episodes 3] [--train-steps 0]
"""
import argparse
import contextlib
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict

from _common import PKG, host_reference_ms, pin_to_one_core, report

import numpy as np

from offload_nav.nav.costmap import Costmap
from offload_nav.nav.dwa import DWAPlanner
from offload_nav.nav.global_planner import GlobalPlanner
from offload_nav.net.cloud_link import CloudLink
from offload_nav.offload import graph as graph_module
from offload_nav.offload import mdp
from offload_nav.offload.baselines import make_policy
from offload_nav.offload.env import make_env
from offload_nav.sim.bullet_world import BulletWorld
from offload_nav.sim.lidar import PlanarLidar
from offload_nav.slam.grid_slam import GridSlam

DEFAULT_POLICY = PKG / "models" / "offload_ddqn.pt"


class ComponentTimer:
    """Wall seconds spent inside each component's entry points (nested calls counted once, by the
    outermost timed component)."""

    def __init__(self):
        self.seconds = defaultdict(float)
        self._depth = 0

    def wrap(self, name: str, fn):
        def timed(*args, **kwargs):
            if self._depth:
                return fn(*args, **kwargs)
            self._depth += 1
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[name] += time.perf_counter() - t0
                self._depth -= 1
        return timed


@contextlib.contextmanager
def timed_components(timer: ComponentTimer, env):
    """Patches the components' entry points for the duration (class attributes; restored after)."""
    def slam_name(slam):
        return "robot_slam" if slam is env.graph.robot_slam else "cloud_slam"

    def per_slam(method):
        def call(self, *args, **kwargs):
            return timer.wrap(slam_name(self), method)(self, *args, **kwargs)
        return call

    patches = [(PlanarLidar, "cast", "lidar"), (BulletWorld, "robot_contact", "physics"),
               (BulletWorld, "near_world", "physics"), (CloudLink, "send_scan", "link"),
               (CloudLink, "deliver", "link"), (CloudLink, "map_from_cloud", "link"),
               (Costmap, "__init__", "costmap"), (GlobalPlanner, "plan", "global_planner"),
               (DWAPlanner, "compute", "local_planner")]
    saved = [(cls, attr, getattr(cls, attr)) for cls, attr, _ in patches]
    saved += [(GridSlam, a, getattr(GridSlam, a)) for a in ("process", "occupancy_percent")]
    saved.append((graph_module, "fuse", graph_module.fuse))
    try:
        for cls, attr, name in patches:
            setattr(cls, attr, timer.wrap(name, getattr(cls, attr)))
        for a in ("process", "occupancy_percent"):
            setattr(GridSlam, a, per_slam(getattr(GridSlam, a)))
        graph_module.fuse = timer.wrap("fusion", graph_module.fuse)
        yield timer
    finally:
        for owner, attr, original in saved:
            setattr(owner, attr, original)


def play(env, episodes: int, timer=None):
    """Episodes of all-cloud and of the heuristic; returns sim s, wall s, decisions, rtf per policy
    and CPU s. With ``timer`` the components' entry points are timed (the wrappers cost a few per cent)."""
    sim_s = wall_s = cpu_s = 0.0
    steps = 0
    per_policy = {}
    for name in ("all-cloud", "heuristic"):
        policy = make_policy(name)
        for ep in range(episodes):
            t0, c0 = time.perf_counter(), time.process_time()
            obs, info = env.reset(seed=ep)
            n = 0
            with timed_components(timer, env) if timer is not None else contextlib.nullcontext():
                while True:
                    obs, r, term, trunc, info = env.step(policy.act(obs, info))
                    n += 1
                    if term or trunc:
                        break
            dt = time.perf_counter() - t0
            cpu_s += time.process_time() - c0
            sim_s += env.t
            wall_s += dt
            steps += n
            per_policy.setdefault(name, []).append(env.t / dt)
            print(f"  {name} episode {ep}{' (timed components)' if timer else ''}: {env.t:.0f} sim s in "
                  f"{dt:.2f} s wall ({env.t / dt:.1f}x), {n} decisions, success {info['episode']['success']}",
                  flush=True)
    return sim_s, wall_s, steps, per_policy, cpu_s


def bench_env(episodes: int, host_refs: list):
    """The real-time factor (plain episodes), then the same episodes with the components timed; the
    host reference workload timed before, between and after (appended to ``host_refs``)."""
    env = make_env("OffloadNav-DeadEnd-v0")
    host_refs.append(host_reference_ms())
    sim_s, wall_s, steps, per_policy, cpu_s = play(env, episodes)
    host_refs.append(host_reference_ms())
    timer = ComponentTimer()
    t_sim, t_wall, _, _, _ = play(env, episodes, timer)
    host_refs.append(host_reference_ms())
    env.close()
    components = {name: (t_sim / (t_wall - sec), sec / t_wall) for name, sec in sorted(timer.seconds.items())}
    rest = t_wall - sum(timer.seconds.values())    # navigator logic, MDP state, reward, the env's loop
    components["other"] = (t_sim / (t_wall - rest), rest / t_wall)
    return sim_s / wall_s, steps / wall_s, {k: float(np.mean(v)) for k, v in per_policy.items()}, components, \
        sim_s / cpu_s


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
    host_refs = []
    rtf, sps, per_policy, components, rtf_cpu = bench_env(args.episodes, host_refs)
    host_ref = float(np.median(host_refs))
    figures = {f"env_rtf_{k.replace('-', '_')}": round(v, 1) for k, v in per_policy.items()}
    for name, (rtf_off, share) in components.items():
        figures[f"env_rtf_{name}_off"] = round(rtf_off, 1)
    for name, (rtf_off, share) in components.items():
        figures[f"share_{name}"] = round(share, 3)
    notes = []
    with tempfile.TemporaryDirectory() as tmp:
        policy_file = str(DEFAULT_POLICY) if DEFAULT_POLICY.exists() else fresh_policy_file(tmp)
        if policy_file != str(DEFAULT_POLICY):
            notes.append(f"no shipped policy at {DEFAULT_POLICY}: inference timed on an untrained network")
        inference = bench_inference(policy_file)
        train_minutes = float("nan")
        if args.train_steps > 0:
            t0 = time.perf_counter()
            # timed only: a short run need not learn
            subprocess.run([sys.executable, str(PKG / "scripts" / "train"), "--algo", "ddqn", "--steps",
                            str(args.train_steps), "--out", os.path.join(tmp, "train"), "--quiet",
                            "--allow-untrained"], check=True)
            train_minutes = (time.perf_counter() - t0) / 60.0
            notes.append(f"train_default_minutes: a fresh {args.train_steps}-step Double DQN run timed here")
        elif DEFAULT_POLICY.exists():
            import torch
            meta = torch.load(DEFAULT_POLICY, weights_only=True)["metadata"]
            train_minutes = float(meta.get("extra", {}).get("train_minutes", float("nan")))
            notes.append(f"train_default_minutes: recorded when {DEFAULT_POLICY.name} was trained "
                         f"({meta.get('extra', {}).get('command', '?')})")
    # the same per CPU second of this process: time stolen by other processes or a hypervisor is left out
    figures.update(env_rtf=round(rtf, 1), env_rtf_cpu=round(rtf_cpu, 1), host_ref_ms=round(host_ref, 2),
                   host_ref_spread=round(max(host_refs) / min(host_refs), 3),
                   env_sim_s_per_host_ref=round(rtf * host_ref / 1000.0, 3), env_steps_per_s=round(sps, 1),
                   policy_inference_ms=round(inference, 4), train_default_minutes=round(train_minutes, 1))
    report("env_speed", figures, notes)


if __name__ == "__main__":
    main()
