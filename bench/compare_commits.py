#!/usr/bin/env python3
"""Speed of this checkout against another commit's, run alternately on one core.

A shared host's speed can drift by tens of percent within minutes, so two benches run
one after the other (or at once, one core each) can disagree by more than a change gains. Here a worker
process of each checkout waits on the same core, and they run by turns, the same work each turn
(env episodes, or a recorded SLAM drive): both see the same phases of the host. Each turn's figure is
per CPU second of the worker; the result is the median of the pairs' ratios (this checkout / base).

The base is a built checkout (--base-dir), or a commit (--base REV): then a git worktree of it is made
under bench/results/base-REV and built there first (a few minutes, once).

env: episodes of the dead-end world (all-cloud and heuristic, seeds 0-2), sim s per CPU s.
slam: the icp back-end over two recorded 600-scan sim drives of 12 m scans (dead_end, office), ms per scan.

Usage: python bench/compare_commits.py (--base REV | --base-dir DIR) [--what env,slam] [--reps 6]
"""
import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

from _common import RESULTS, ROOT, pin_to_one_core, report

WORKER = r'''
import pickle, sys, time
what = sys.argv[1]
if what == "env":
    from offload_nav.offload.baselines import make_policy
    from offload_nav.offload.env import make_env
    env = make_env("OffloadNav-DeadEnd-v0")
else:
    from offload_nav.slam.grid_slam import GridSlam, SlamConfig
    drives = pickle.load(open(sys.argv[2], "rb"))
print("ready", flush=True)
for line in sys.stdin:
    a, b = line.split()
    if what == "env":
        policy = make_policy(a)
        obs, info = env.reset(seed=int(b))
        t0, sim0 = time.process_time(), env.t
        while True:
            obs, r, te, tr, info = env.step(policy.act(obs, info))
            if te or tr:
                break
        print("figure", (env.t - sim0) / (time.process_time() - t0), flush=True)
    else:
        d = drives[a]
        lx, ly, lz, lyaw = d["laser"]
        slam = GridSlam(SlamConfig(method="icp", laser_x=lx, laser_y=ly, laser_z=lz, laser_yaw=lyaw))
        args = (d["angle_min"], d["angle_increment"], d["range_min"], d["range_max"])
        t0 = time.process_time()
        for ranges, t, odom in d["scans"]:
            slam.process(ranges, *args, odom, t)
        print("figure", (time.process_time() - t0) / len(d["scans"]) * 1e3, flush=True)
'''


def built_base(args) -> Path:
    if args.base_dir:
        base = Path(args.base_dir).resolve()
    else:
        rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.base], check=True,
                             capture_output=True, text=True).stdout.strip()
        base = RESULTS / f"base-{rev}"
        if not base.exists():
            print(f"[compare] a worktree of {rev} in {base}, then its build (minutes, once)", flush=True)
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(base), rev], check=True)
    if not (base / "env.sh").exists():
        raise SystemExit(f"{base}: not an offload_nav checkout (no env.sh)")
    venv = base / ".venv"
    if not venv.exists():
        venv.symlink_to(ROOT / ".venv")      # the same interpreter and wheels: only the code differs
    if not any((base / "catkin_ws" / "devel").glob("lib/python3/dist-packages/offload_nav/_slam_core*.so")):
        cmd = (f"source {base}/env.sh >/dev/null 2>&1; cd {base}/catkin_ws && catkin_make -j1 "
               f"-DPYTHON_EXECUTABLE={ROOT}/.venv/bin/python -DCMAKE_BUILD_TYPE=Release")
        subprocess.run(["bash", "-c", cmd], check=True, stdout=subprocess.DEVNULL)
    return base


def record_drives(path: Path) -> None:
    """Two 600-scan drives of 12 m scans (as slam_speed.py records them), for the slam comparison."""
    import pickle
    from _drive import record_drive
    drives = {}
    for world in ("dead_end.yaml", "office.yaml"):
        d = record_drive(world, 600, speed=1.5)
        d["scans"] = [(r, t, odom) for r, t, odom, *_ in d["scans"]]
        drives[world] = d
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    with open(tmp, "wb") as fh:
        pickle.dump(drives, fh)
    os.replace(tmp, path)


class Worker:
    def __init__(self, checkout: Path, core: int, what: str, drives: Path, script: Path):
        cmd = f"source {checkout}/env.sh >/dev/null 2>&1; exec taskset -c {core} python {script} {what} {drives}"
        self.proc = subprocess.Popen(["bash", "-c", cmd], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     text=True)
        self.read("ready")

    def read(self, tag: str) -> str:
        for line in self.proc.stdout:       # (pybullet prints its build time first)
            if line.startswith(tag):
                return line
        raise SystemExit(f"a worker ended early (exit {self.proc.wait()})")

    def run(self, a, b) -> float:
        self.proc.stdin.write(f"{a} {b}\n")
        self.proc.stdin.flush()
        return float(self.read("figure").split()[1])

    def close(self):
        self.proc.stdin.close()
        self.proc.wait()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument("--base", help="the commit to compare with (a worktree of it is built)")
    group.add_argument("--base-dir", help="an already built checkout to compare with")
    ap.add_argument("--what", default="env,slam", help="env, slam or both (comma-separated)")
    ap.add_argument("--reps", type=int, default=6, help="turns of each workload per checkout")
    args = ap.parse_args()
    core = pin_to_one_core()
    base = built_base(args)
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
    drives = RESULTS / "compare_drives.pkl"       # recorded here, read by the workers: our own file
    script = RESULTS / "compare_worker.py"
    script.write_text(WORKER)
    figures, notes = {}, [f"this checkout ({head}, {ROOT}) against {base}, alternately on core {core}"]
    for what in args.what.split(","):
        if what == "slam" and not drives.exists():
            record_drives(drives)
        workers = {k: Worker(path, core, what, drives, script) for k, path in (("base", base), ("this", ROOT))}
        loads = ([(p, s) for p in ("all-cloud", "heuristic") for s in range(3)] if what == "env" else
                 [(w, 0) for w in ("dead_end.yaml", "office.yaml")])
        for load in loads:
            got = {"base": [], "this": []}
            for rep in range(args.reps):
                for k in ("base", "this") if rep % 2 == 0 else ("this", "base"):
                    got[k].append(workers[k].run(*load))
            ratio = statistics.median(t / b for b, t in zip(got["base"], got["this"]))
            key = f"{what}_{load[0].replace('.yaml', '').replace('-', '_')}" + (f"_seed{load[1]}" if what == "env" else "")
            unit = "rtf_cpu" if what == "env" else "ms_per_scan"
            figures[f"{key}_base_{unit}"] = round(statistics.median(got["base"]), 3)
            figures[f"{key}_this_{unit}"] = round(statistics.median(got["this"]), 3)
            figures[f"{key}_ratio"] = round(ratio, 3)
            print(f"[compare] {key}: base {figures[f'{key}_base_{unit}']}, this {figures[f'{key}_this_{unit}']} "
                  f"{unit}; this / base {ratio:.3f}", flush=True)
        for w in workers.values():
            w.close()
        ratios = [v for k, v in figures.items() if k.startswith(what + "_") and k.endswith("_ratio")]
        figures[f"{what}_ratio_median"] = round(statistics.median(ratios), 3)
    notes.append("env: sim s per CPU s (higher is faster); slam: ms per scan (lower is faster)")
    report("compare_commits", figures, notes)


if __name__ == "__main__":
    sys.exit(main())
