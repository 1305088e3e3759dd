#!/usr/bin/env python3
"""Scaling beyond one process: parallel evaluation on Ray, vector-env training, Ray's own overhead.

eval: the evaluation of docs/offloading.md, `evaluate --seeds 3 --held-out` (every default policy: 189 episodes with the shipped models),
with --workers 1 (serial, no Ray) and --workers 2 (a local Ray started by the command), each into a
fresh folder; episodes per second of the whole command, Ray's start included, and the speedup. The
runs take turns in --reps pairs (1 then 2 workers, then 2 then 1, ...) and the speedup is the median of
the pairs' ratios (eval_speedup_2_pairs lists them): a shared host's speed can drift by tens of percent
within minutes, more than one pair run minutes apart could tell from the speedup. Ray's
start (ray.init) is also timed alone, so the speedup after it can be read off:
eval_speedup_2_after_start. eval_small: 3 policies x 4 worlds x --seeds, where Ray's fixed start and
stop (about 7 s) weigh more.
train: `train --algo ddqn --env OffloadNav-Mixed-v0 --steps N --warm-start 0` with --envs 1 and --envs 2;
env steps (decisions) per wall second of the whole command (imports and starting the env processes
included: a few seconds, so N should be well above learning_starts, 1000).
ray: round trip of one trivial task (submit and get, one after the other), in ms, on a local Ray.
Both cores are used (no pinning). Run it on an otherwise idle machine.
Usage: python bench/scale.py [--seeds 6] [--train-steps 1500] [--reps 2]
"""
import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

from _common import PKG, report

EVAL_POLICIES = ["all-cloud", "heuristic", str(PKG / "models" / "offload_ddqn.pt")]
EVAL_WORLDS = ["dead_end.yaml", "office.yaml", "open_room.yaml", "cylinders.yaml"]


def timed(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def bench_eval(tmp: str, name: str, eval_args: list[str], reps: int) -> dict:
    """The same `evaluate` with --workers 1 and 2, each into a fresh folder, `reps` pairs taking turns
    (1 then 2, then 2 then 1, ...): a shared host's speed can drift by tens of percent within minutes, so each pair's
    ratio is of two runs side by side, and the median of the pairs' ratios is the figure. Wall seconds
    (the medians) and episodes."""
    walls, ratios, episodes = {1: [], 2: []}, [], set()
    for rep in range(reps):
        pair = {}
        for workers in ((1, 2) if rep % 2 == 0 else (2, 1)):
            folder = os.path.join(tmp, f"{name}_{workers}_{rep}")
            cmd = [sys.executable, str(PKG / "scripts" / "evaluate"), *eval_args, "--workers", str(workers),
                   "--out", folder, "--quiet"]
            pair[workers] = wall = timed(cmd)
            walls[workers].append(wall)
            with open(os.path.join(folder, "episodes.csv")) as f:
                n = sum(1 for _ in f) - 1
            episodes.add(n)
            print(f"  evaluate ({name}) --workers {workers}: {n} episodes in {wall:.1f} s", flush=True)
        ratios.append(pair[1] / pair[2])
    if len(episodes) != 1:
        raise SystemExit(f"{name}: the runs played different numbers of episodes: {sorted(episodes)}")
    return {"episodes": episodes.pop(), "wall_1": statistics.median(walls[1]),
            "wall_2": statistics.median(walls[2]), "speedup": statistics.median(ratios), "ratios": ratios}


def bench_train(tmp: str, steps: int) -> dict:
    out = {}
    for envs in (1, 2):
        cmd = [sys.executable, str(PKG / "scripts" / "train"), "--algo", "ddqn", "--env", "OffloadNav-Mixed-v0",
               "--steps", str(steps), "--envs", str(envs), "--warm-start", "0",
               "--out", os.path.join(tmp, f"train_{envs}"),
               "--no-resume", "--quiet"]
        wall = timed(cmd)
        out[envs] = steps / wall
        print(f"  train --envs {envs}: {steps} steps in {wall:.1f} s", flush=True)
    return out


def bench_ray(tasks: int = 200) -> dict:
    import ray
    t0 = time.perf_counter()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    init_s = time.perf_counter() - t0
    try:
        @ray.remote
        def nothing(x):
            return x

        ray.get([nothing.remote(i) for i in range(20)])      # workers up
        t0 = time.perf_counter()
        for i in range(tasks):
            ray.get(nothing.remote(i))
        per_task_ms = (time.perf_counter() - t0) / tasks * 1e3
    finally:
        ray.shutdown()
    return {"init_s": init_s, "per_task_ms": per_task_ms}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=6, help="evaluation seeds per (policy, world)")
    ap.add_argument("--train-steps", type=int, default=1500, help="training steps per run")
    ap.add_argument("--reps", type=int, default=2, help="serial / 2-worker pairs per evaluation (alternating)")
    args = ap.parse_args()
    print(f"scaling on {os.cpu_count()} cores", flush=True)
    ray_figures = bench_ray()
    print(f"  ray.init {ray_figures['init_s']:.1f} s, {ray_figures['per_task_ms']:.2f} ms per task", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        # the evaluation of docs/offloading.md (every default policy, the training and held-out worlds), then a
        # smaller one, where Ray's fixed start weighs more
        ev = bench_eval(tmp, "standard", ["--seeds", "3", "--held-out"], args.reps)
        small = bench_eval(tmp, "small", ["--policies", *EVAL_POLICIES, "--worlds", *EVAL_WORLDS,
                                          "--seeds", str(args.seeds)], args.reps)
        tr = bench_train(tmp, args.train_steps)
    n, m = ev["episodes"], small["episodes"]
    figures = {
        "eval_episodes": n,
        "eval_episodes_per_s_1": round(n / ev["wall_1"], 3),
        "eval_episodes_per_s_2": round(n / ev["wall_2"], 3),
        "eval_speedup_2": round(ev["speedup"], 2),
        "eval_speedup_2_pairs": " ".join(f"{r:.2f}" for r in ev["ratios"]),
        "eval_speedup_2_after_start": round(ev["wall_1"] / max(1e-9, ev["wall_2"] - ray_figures["init_s"]), 2),
        "eval_small_episodes": m,
        "eval_small_speedup_2": round(small["speedup"], 2),
        "eval_small_speedup_2_pairs": " ".join(f"{r:.2f}" for r in small["ratios"]),
        "train_steps_per_s_envs_1": round(tr[1], 2),
        "train_steps_per_s_envs_2": round(tr[2], 2),
        "train_speedup_envs_2": round(tr[2] / tr[1], 2),
        "ray_init_s": round(ray_figures["init_s"], 2),
        "ray_task_overhead_ms": round(ray_figures["per_task_ms"], 2),
    }
    notes = ["eval: `evaluate --seeds 3 --held-out` (every default policy), whole command (Ray's start "
             f"included in --workers 2); speedups: the median of {args.reps} side-by-side pairs' ratios "
             "(_pairs), episodes per second and _after_start from the median walls",
             f"eval_small: {len(EVAL_POLICIES)} policies x {len(EVAL_WORLDS)} worlds x {args.seeds} seeds",
             f"train: ddqn on OffloadNav-Mixed-v0, {args.train_steps} steps, whole command"]
    report("scale", figures, notes)


if __name__ == "__main__":
    main()
