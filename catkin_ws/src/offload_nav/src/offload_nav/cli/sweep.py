"""``rosrun offload_nav sweep``: trains and evaluates a grid of algorithms x reward priorities x worlds x
seeds as Ray tasks, on this machine or a Ray cluster, and tabulates it.

    sweep --algos dqn ddqn ppo --priorities balance cloud_efficiency --seeds 3 --worlds dead_end.yaml \\
          office.yaml --steps 3000 --eval-seeds 3 --out results/sweep

A trial is one (algo, priority, world, seed): ``train`` (in-process, ``--out DIR/trials/<trial>``) on the
world (or on the worlds of an ``--env`` id), then its policy played on those worlds for
``--eval-seeds`` episodes each, in fresh envs built as ``evaluate`` builds them (returns under the
trial's own priority). Each trial is a Ray task; Ray retries a trial whose worker or node dies
(``--retries``), and the retry resumes the training from its checkpoint in the trial's folder.

The parent writes each finished trial's ``DIR/trials/<trial>/result.json`` atomically when the task
returns it: that file is the commit, so a retried trial is counted once, and running the command again
skips the trials that have one (and starts no Ray when none is left). ``DIR/summary.md`` and
``summary.csv``: per configuration (algo x priority x world) the mean and standard error over seeds of
each trial's evaluation figures; ``DIR/sweep.png``: scan computation against success per configuration.
Without ``--address`` (or ``RAY_ADDRESS``) Ray starts embedded with ``--workers`` CPUs; on a cluster
every node needs this package (source env.sh before ``ray start``), and ``--out`` should be a shared
folder for the retries to find the checkpoints (the results come back through Ray either way).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from offload_nav.core.file_io import append_line, save_figure_atomic, write_bytes_atomic, write_text_atomic
from offload_nav.offload import evaluation, mdp

ALGOS = ("dqn", "ddqn", "ppo")            # as train's --algo
# the figures of a trial (its means over its evaluation episodes) that the table averages over seeds
METRICS = ("success_rate", "cloud_queries", "scan_computation", "time_to_goal", "collisions", "return")
RESULT_FORMAT = "offload_nav.sweep_trial"
RESULT_VERSION = 1
# what a result was made with: a rerun with other values must not mix its trials into the table
SPEC_KEYS = ("algo", "priority", "world", "env", "worlds", "seed", "steps", "eval_seeds", "max_episode_time",
             "warm_start")


class SweepError(Exception):
    """A finished trial's file cannot be used (unreadable, or made with other settings): exit 2."""


def parse_args(argv=None):
    from offload_nav.offload.env import ENV_IDS
    p = argparse.ArgumentParser(prog="sweep", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algos", nargs="+", choices=ALGOS, default=list(ALGOS), help="train's --algo values")
    p.add_argument("--priorities", nargs="+", choices=tuple(mdp.PRIORITY_PRESETS), default=["balance"],
                   help="reward presets (offload.mdp.PRIORITY_PRESETS)")
    p.add_argument("--seeds", nargs="+", type=int, default=[3], help="one number N: seeds 0..N-1; several: "
                   "those seeds")
    p.add_argument("--worlds", nargs="+", default=None, help="world files, one configuration each "
                   "(default: dead_end.yaml unless --env is given)")
    p.add_argument("--env", dest="env_ids", nargs="+", choices=tuple(ENV_IDS), default=None,
                   help="registered env ids, one configuration each (trained and evaluated on its worlds)")
    p.add_argument("--steps", type=int, default=3000, help="training steps per trial")
    p.add_argument("--eval-seeds", type=int, default=3, help="evaluation episodes per trial and world")
    p.add_argument("--max-episode-time", type=float, default=None, help="sim seconds per episode, training "
                   "and evaluation")
    p.add_argument("--warm-start", type=int, default=None, help="DQN/DDQN: heuristic episodes first "
                   "(train's --warm-start)")
    p.add_argument("--out", default="results/sweep", help="output folder: one folder per trial, the "
                   "results table and its figures (a rerun keeps the finished trials; default %(default)s)")
    p.add_argument("--workers", type=int, default=None, help="trials at a time (default: the CPUs of this "
                   "machine, or of the cluster)")
    p.add_argument("--address", default=None, help="HOST:PORT of a running Ray cluster (default: "
                   "$RAY_ADDRESS, else Ray starts locally)")
    p.add_argument("--retries", type=int, default=3, help="times Ray reruns a trial whose worker died")
    p.add_argument("--allow-untrained", action="store_true", help="train's --allow-untrained: trials whose "
                   "--steps end before the first update (a smoke test of the sweep)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    args = p.parse_args(argv)
    for flag, value, low in (("--steps", args.steps, 1), ("--eval-seeds", args.eval_seeds, 1),
                             ("--retries", args.retries, 0), ("--workers", args.workers or 1, 1)):
        if value < low:
            p.error(f"{flag} must be >= {low}, not {value}")
    if any(s < 0 for s in args.seeds):
        p.error(f"--seeds: seeds are >= 0, not {args.seeds}")
    args.seeds = list(range(args.seeds[0])) if len(args.seeds) == 1 else unique(args.seeds)
    if not args.seeds:
        p.error("--seeds 0: no seeds")
    if args.worlds is None and args.env_ids is None:
        args.worlds = ["dead_end.yaml"]
    for w in args.worlds or []:
        problem = world_problem(w)
        if problem:
            p.error(f"--worlds: {problem}")
    args.algos, args.priorities = unique(args.algos), unique(args.priorities)
    for algo in args.algos:     # train refuses such trials: say so once, before any starts
        refused = short_trial(args, algo)
        if refused:
            p.error(f"--steps: {refused}")
    args.worlds, args.env_ids = unique(args.worlds or []), unique(args.env_ids or [])
    stems = [trial_stem(t) for t in args.worlds + args.env_ids]
    clash = sorted({s for s in stems if stems.count(s) > 1})
    if clash:
        p.error(f"--worlds: two worlds named {clash[0]!r}: their trials would share a folder")
    return args


def unique(items: list) -> list:
    return list(dict.fromkeys(items))


def world_problem(world: str) -> Optional[str]:
    """Why ``world`` cannot be a trial's world (None: it can)."""
    from offload_nav.core.paths import resolve
    from offload_nav.world import load_world
    path = resolve(world, "worlds")
    if not path.exists():
        return f"no world file {world!r} (neither from the cwd nor in the package's worlds/)"
    try:
        loaded = load_world(path)
    except (OSError, ValueError) as exc:
        return f"{world}: {exc}"
    if loaded.network is None:
        return f"{world}: the world has no 'network' section: offloading needs one"
    return None


def trial_stem(target: str) -> str:
    return target if not target.endswith((".yaml", ".yml", ".sdf", ".world")) else Path(target).stem


@dataclass(frozen=True)
class Trial:
    algo: str
    priority: str
    world: str           # a world file, or an env id: the configuration's world column
    seed: int

    @property
    def id(self) -> str:
        return f"{self.algo}-{self.priority}-{trial_stem(self.world)}-s{self.seed}"

    @property
    def config(self) -> tuple:
        return (self.algo, self.priority, self.world)


def plan_trials(args) -> list[Trial]:
    """Every trial of the grid, configuration by configuration (algos, then priorities, then worlds)."""
    return [Trial(a, p, w, s) for a in args.algos for p in args.priorities for w in args.worlds + args.env_ids
            for s in args.seeds]


def short_trial(args, algo: str):
    """Why train would refuse this sweep's trials of ``algo`` as too short to learn (None: it would not)."""
    from offload_nav.cli import train
    spec = {"algo": algo, "priority": "balance", "env": "OffloadNav-DeadEnd-v0", "steps": args.steps, "seed": 0,
            "custom_worlds": False, "max_episode_time": None, "warm_start": args.warm_start,
            "allow_untrained": args.allow_untrained}
    # train's own parse of the command a trial runs: every field its check reads is set as in the trial
    return train.refuse_short_run(train.parse_args(train_argv(spec, Path("unused"))))


def trial_spec(args, trial: Trial) -> dict:
    """Everything a trial's result depends on (the task's only input besides its folder)."""
    from offload_nav.cli.evaluate import options_world
    from offload_nav.offload.env import ENV_IDS
    if trial.world in ENV_IDS:
        env, worlds = trial.world, list(ENV_IDS[trial.world]["worlds"])
    else:   # train's --env only names the default worlds, which --worlds replaces
        env, worlds = "OffloadNav-DeadEnd-v0", [options_world(trial.world)]
    return {"trial": trial.id, "algo": trial.algo, "priority": trial.priority, "world": trial.world, "env": env,
            "worlds": worlds, "custom_worlds": trial.world not in ENV_IDS, "seed": trial.seed,
            "steps": args.steps, "eval_seeds": args.eval_seeds, "max_episode_time": args.max_episode_time,
            "warm_start": args.warm_start, "allow_untrained": args.allow_untrained}


# --- one trial (a Ray task) ----------------------------------------------------------------------

def train_argv(spec: dict, folder: Path) -> list[str]:
    argv = ["--algo", spec["algo"], "--priority", spec["priority"], "--env", spec["env"],
            "--steps", str(spec["steps"]), "--seed", str(spec["seed"]), "--out", str(folder), "--quiet"]
    if spec["custom_worlds"]:
        argv += ["--worlds", *spec["worlds"]]
    if spec["max_episode_time"]:
        argv += ["--max-episode-time", str(spec["max_episode_time"])]
    if spec["warm_start"] is not None:
        argv += ["--warm-start", str(spec["warm_start"])]
    if spec.get("allow_untrained"):
        argv += ["--allow-untrained"]
    return argv


def finite(x):
    """NaN as None: result.json stays strict JSON."""
    return None if isinstance(x, float) and math.isnan(x) else x


def run_trial(spec: dict, folder: str) -> dict:
    """Trains and evaluates one trial; returns its result (the parent commits it). Writes, in the
    trial's folder, the training's files, ``worker.pid`` and one ``attempts.log`` line per attempt."""
    from offload_nav.cli import train
    from offload_nav.cli.ray_cluster import pin_threads
    from offload_nav.offload.baselines import make_policy
    pin_threads()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_text_atomic(folder / "worker.pid", f"{os.getpid()}\n")
    append_line(folder / "attempts.log", json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                                     "started": time.time()}))
    t0 = time.monotonic()
    argv = train_argv(spec, folder)
    try:
        rc = train.main(argv)        # resumes from folder/checkpoint.pt after a killed attempt
    except SystemExit as exc:        # argparse's: as an error of the trial, not a dead worker to retry
        rc = exc.code
    if rc != 0:
        raise RuntimeError(f"train {' '.join(argv)} exited {rc}")
    train_s = time.monotonic() - t0
    policy = make_policy(str(folder / "policy.pt"))
    episodes = []
    for world in spec["worlds"]:
        env = evaluation.make_eval_env(world, 0.0, policy.ranges, spec["priority"],
                                       max_episode_time=spec["max_episode_time"], diagnostics=False)
        try:
            for seed in range(spec["eval_seeds"]):
                row, _, _ = evaluation.play(env, policy, ("train", world, 0.0, spec["trial"], seed))
                episodes.append({k: finite(v) for k, v in row.items()})
        finally:
            env.close()
    figures = evaluation.summarise(episodes)[0]
    result = {"format": RESULT_FORMAT, "version": RESULT_VERSION, "trial": spec["trial"],
              "spec": {k: spec[k] for k in SPEC_KEYS},
              "figures": {m: finite(figures[m]) for m in METRICS if m != "return"},
              "episodes": episodes, "train_s": round(train_s, 2), "wall_s": round(time.monotonic() - t0, 2),
              "host": socket.gethostname(), "pid": os.getpid(),
              "policy": (folder / "policy.pt").read_bytes().hex()}
    result["figures"]["return"] = finite(evaluation.mean_se([r["episode_return"] for r in episodes])[0])
    return result


# --- results -------------------------------------------------------------------------------------

def result_path(out: Path, trial: Trial) -> Path:
    return out / "trials" / trial.id / "result.json"


def commit(out: Path, result: dict) -> None:
    """The trial's policy (when its folder is on another machine's disk) and then its result.json,
    atomically: the result is the commit that the trial is done."""
    folder = out / "trials" / result["trial"]
    policy = bytes.fromhex(result.pop("policy"))
    if not (folder / "policy.pt").exists() or (folder / "policy.pt").read_bytes() != policy:
        write_bytes_atomic(folder / "policy.pt", policy)
    write_text_atomic(folder / "result.json", json.dumps(result, indent=1) + "\n")


def load_result(path: Path, spec: dict) -> dict:
    """A finished trial's result.json, checked to be of this grid's settings."""
    try:
        result = json.loads(path.read_text())
        if result.get("format") != RESULT_FORMAT:
            raise ValueError(f"not a sweep result (format {result.get('format')!r})")
        made = result["spec"]
        result["figures"]       # noqa: B018 (a result without figures is unusable)
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise SweepError(f"{path}: unreadable trial result ({exc}); delete it to run the trial again") from None
    wanted = {k: spec[k] for k in SPEC_KEYS}
    diff = [k for k in SPEC_KEYS if made.get(k) != wanted[k]]
    if diff:
        k = diff[0]
        raise SweepError(f"{path} was made with {k} {made.get(k)!r}, this sweep asks for {wanted[k]!r}: "
                         "use another --out (or delete the trial folder to run it again)")
    return result


def summarise(trials: list[Trial], results: dict[str, dict]) -> list[dict]:
    """One row per configuration, in grid order: the seeds found (and missing), and the mean and
    standard error over those seeds of each figure."""
    rows = []
    for config in unique([t.config for t in trials]):
        of_config = [t for t in trials if t.config == config]
        found = [t for t in of_config if t.id in results]
        row = {"algo": config[0], "priority": config[1], "world": config[2], "trials": len(found),
               "seeds": " ".join(str(t.seed) for t in found),
               "missing": " ".join(str(t.seed) for t in of_config if t.id not in results)}
        for m in METRICS:
            vals = [results[t.id]["figures"].get(m) for t in found]
            row[m], row[m + "_se"] = evaluation.mean_se([math.nan if v is None else float(v) for v in vals])
        rows.append(row)
    return rows


def write_summary(out: Path, rows: list[dict], eval_seeds: int) -> str:
    fields = ["algo", "priority", "world", "trials", "seeds", "missing"] + [x for m in METRICS for x in (m, m + "_se")]
    write_text_atomic(out / "summary.csv", evaluation.table_csv(rows, fields))

    def cells(r):
        return r["algo"], r["priority"], r["world"], r["seeds"] + (f" (missing {r['missing']})" if r["missing"] else "")
    md = evaluation.table_markdown(rows, ("algo", "priority", "world", "seeds"), cells, METRICS)
    md += ["", f"mean ± standard error over seeds of each trial's mean over its {eval_seeds} evaluation "
           "episode(s) per world; time to goal over successful episodes only; the return is under the "
           "trial's own priority, so compare it within a priority only."]
    text = "\n".join(md) + "\n"
    write_text_atomic(out / "summary.md", text)
    return text


def plot_sweep(out: Path, rows: list[dict]) -> None:
    """Scan computation against success rate, one point per configuration with its SE bars; one
    panel per world."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    worlds = unique([r["world"] for r in rows])
    priorities = unique([r["priority"] for r in rows])
    colors = dict(zip(ALGOS, ("tab:blue", "tab:orange", "tab:green")))   # algo: colour, priority: marker
    fig, axes = plt.subplots(1, len(worlds), figsize=(5.5 * len(worlds), 4.5), squeeze=False)
    for ax, world in zip(axes[0], worlds):
        for r in (r for r in rows if r["world"] == world and r["trials"]):
            ax.errorbar(r["scan_computation"], r["success_rate"], xerr=r["scan_computation_se"],
                        yerr=r["success_rate_se"], fmt="os^Dv"[priorities.index(r["priority"]) % 5],
                        color=colors.get(r["algo"], "tab:gray"), capsize=3,
                        label=f"{r['algo']} {r['priority']} (n={r['trials']})")
        ax.set_xlabel("scan computation per episode (range x beams)")
        ax.set_ylabel("success rate")
        ax.set_ylim(-0.05, 1.05)
        ax.set_title(world, fontsize=10)
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    save_figure_atomic(fig, out / "sweep.png", dpi=90)
    plt.close(fig)


def report(out: Path, trials: list[Trial], results: dict[str, dict], eval_seeds: int) -> str:
    rows = summarise(trials, results)
    text = write_summary(out, rows, eval_seeds)
    plot_sweep(out, rows)
    return text


# --- the run -------------------------------------------------------------------------------------

def minutes(seconds: float) -> str:
    return f"{int(seconds // 60)}:{int(seconds % 60):02d}"


def failure(exc) -> str:
    """One line for a failed trial: the trial's own exception (a RayTaskError's cause, whose text is
    Ray's traceback banner), else Ray's reason (a worker or node that died too often)."""
    cause = getattr(exc, "cause", None)
    err = cause if isinstance(cause, BaseException) else exc
    lines = [line for line in str(err).splitlines() if line.strip()]
    return f"{type(err).__name__}: {lines[-1] if cause is not None and lines else (lines[0] if lines else '')}"


def run_trials(args, out: Path, todo: list[tuple[Trial, dict]], done: int, total: int,
               results: dict[str, dict]) -> list[str]:
    """Runs ``todo`` as Ray tasks; commits each result as it returns. Returns the failed trials' lines."""
    from offload_nav.cli.ray_cluster import cluster_address, start
    address = cluster_address(args.address)
    ray, owned = start(args.workers or os.cpu_count() or 1, address)
    failed = []
    try:
        # max_calls=1: a fresh worker process per trial, so no trial inherits another's state or memory
        task = ray.remote(num_cpus=1, max_retries=args.retries, max_calls=1)(run_trial)
        limit = args.workers or (int(ray.cluster_resources().get("CPU", 1)) if address else os.cpu_count() or 1)
        waiting, pending, t0, finished = list(todo), {}, time.monotonic(), 0
        while waiting or pending:
            while waiting and len(pending) < limit:
                trial, spec = waiting.pop(0)
                pending[task.remote(spec, str(out / "trials" / trial.id))] = trial
            ready, _ = ray.wait(list(pending), num_returns=1)
            trial = pending.pop(ready[0])
            try:
                result = ray.get(ready[0])
            except ray.exceptions.RayError as exc:     # the trial raised, or died more than --retries times
                failed.append(f"{trial.id}: {failure(exc)}")
                status = "FAILED"
            else:
                commit(out, result)
                results[trial.id] = result
                status = f"done in {result['wall_s']:.0f} s"
            finished += 1
            done += 1
            if not args.quiet:
                elapsed = time.monotonic() - t0
                eta = elapsed / finished * (len(todo) - finished)
                print(f"sweep: [{done}/{total}] {trial.id} {status}; elapsed {minutes(elapsed)}, "
                      f"eta {minutes(eta)}", file=sys.stderr, flush=True)
    finally:
        if owned:
            ray.shutdown()
    return failed


def main(argv=None) -> int:
    args = parse_args(argv)
    out = Path(args.out)
    trials = plan_trials(args)
    results, todo = {}, []
    try:
        for trial in trials:
            spec = trial_spec(args, trial)
            path = result_path(out, trial)
            if path.exists():
                results[trial.id] = load_result(path, spec)
            else:
                todo.append((trial, spec))
    except SweepError as exc:
        print(f"sweep: {exc}", file=sys.stderr)
        return 2
    if results and not args.quiet:
        print(f"sweep: {len(results)} of {len(trials)} trials already done in {out / 'trials'}: skipped",
              file=sys.stderr)
    failed = []
    if todo:
        from offload_nav.cli.ray_cluster import RayError, fail
        try:
            failed = run_trials(args, out, todo, len(results), len(trials), results)
        except RayError as exc:
            return fail("sweep", exc)
    print(report(out, trials, results, args.eval_seeds), end="")
    print(f"sweep: {len(results)}/{len(trials)} trials; table {out / 'summary.md'}, plot {out / 'sweep.png'}")
    if failed:
        print("sweep: failed (run the command again to retry them):\n  " + "\n  ".join(failed), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
