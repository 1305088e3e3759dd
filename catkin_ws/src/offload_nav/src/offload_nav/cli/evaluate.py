"""``rosrun offload_nav evaluate``: every offloading policy over worlds and seeds, the thesis' comparison.

    evaluate --policies all-robot all-cloud oracle oracle-range heuristic models/offload_ddqn.pt --worlds dead_end.yaml \\
             office.yaml --seeds 5 --out results/eval

Runs each (policy, world, seed) episode in the fast env (with the scan ranges the policy was trained
on: a three-range policy gets a three-action env) (``--ros``: through the running ROS graph,
see :class:`offload_nav.ros.ros_env.NavigationEnvROS`), appends it to ``episodes.csv`` and its
trajectory to ``trajectories.jsonl`` as soon as it ends (an interrupted run started again skips the
episodes already there), then writes ``summary.csv`` and ``summary.md`` (per policy and split: mean
and standard error of success rate, time to goal, path length, collisions, cloud queries, bytes,
scan computation, energy; the headline ratios of each learned policy against all-cloud and both
oracles: ``oracle-range``, the thesis' (it scans just beyond the obstacle ahead), and the binary
``oracle``),
``comparison.png`` (the bars of the thesis' figure 3.6) and ``trajectories_<world>.png`` (figure 3.7).
``--held-out`` adds the held-out split: worlds and network conditions not used in training.

Each row has a ``reason`` (``ok``, or why the episode failed or was slow: collision, lost_localisation,
known_dead_end, stuck, no_path, timeout, failed, slow; :mod:`offload_nav.offload.diagnosis`, thresholds
``--diagnosis``) and ``reason_detail``; an episode that is not ``ok`` gets a picture,
``episodes/<policy>_<world>_<seed>.png``: the fused map and the global plan at its longest detour
(``--no-pictures``: none). A folder of an older run, without those columns, resumes (its rows keep them empty).

``--workers N`` (N > 1) plays the episodes as Ray tasks, N at a time, each in a fresh env (an episode's
figures depend only on its seed, so the rows are those of the serial run); the parent appends them as
they finish, so resuming works as above. Ray starts embedded with N CPUs, or ``--address HOST:PORT``
(or ``RAY_ADDRESS``) joins a running cluster. ``--workers 1``, the default, does not import ray.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from offload_nav.core.file_io import (CsvLog, append_jsonl, drop_torn_tail, save_figure_atomic,
                                      write_bytes_atomic, write_text_atomic)
from offload_nav.core.params import to_dict
from offload_nav.offload import mdp
from offload_nav.offload.evaluation import (DEFAULT_POLICIES, EPISODE_FIELDS, HELD_OUT, TRUE_MAP, headline,
                                            make_eval_env, picture_path, play, summarise, summary_tables)

LEARNED_FILES = ("offload_dqn.pt", "offload_ddqn.pt", "offload_ppo.pt", "offload_ddqn_3range.pt")


def parse_args(argv=None):
    from offload_nav.core.paths import package_dir
    p = argparse.ArgumentParser(prog="evaluate", description=__doc__.split("\n\n")[0])
    models = package_dir() / "models"
    default = list(DEFAULT_POLICIES) + [str(models / f) for f in LEARNED_FILES if (models / f).exists()]
    p.add_argument("--policies", nargs="+", default=default,
                   help="baseline names and/or policy files (default: the baselines and models/*.pt); "
                        "true-map adds the reference of the world's exact map (no SLAM, no offloading)")
    p.add_argument("--worlds", nargs="+", default=["dead_end.yaml", "office.yaml", "open_room.yaml",
                                                  "cylinders.yaml"],
                   help="world files of the train split, by name (worlds/) or path (default: %(default)s)")
    p.add_argument("--seeds", type=int, default=3, help="episodes per (policy, world): seeds 0..N-1")
    p.add_argument("--held-out", action="store_true", help="also evaluate the held-out split")
    p.add_argument("--max-episode-time", type=float, default=None, metavar="S",
                   help="sim seconds before an episode ends as failed (default: the env's own limit)")
    p.add_argument("--out", default="results/eval", help="output folder: episodes.csv, trajectories, "
                   "summary.csv / summary.md and the figures (an interrupted run resumes; default %(default)s)")
    p.add_argument("--ros", action="store_true", help="run the episodes through the running ROS graph "
                   "(roslaunch offload_nav offload_nav.launch agent:=false world:=...) instead of the fast env")
    p.add_argument("--workers", type=int, default=1, help="episodes in parallel, as Ray tasks (default 1: "
                   "in this process, without Ray)")
    p.add_argument("--address", default=None, help="HOST:PORT of a running Ray cluster for --workers "
                   "(default: $RAY_ADDRESS, else Ray starts locally)")
    p.add_argument("--diagnosis", default=None, metavar="YAML",
                   help="thresholds of the episode reasons (default: config/diagnosis.yaml's values)")
    p.add_argument("--no-pictures", action="store_true",
                   help="no episodes/<policy>_<world>_<seed>.png of the episodes that are not ok")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    args = p.parse_args(argv)
    if args.workers < 1:
        p.error(f"--workers must be >= 1, not {args.workers}")
    if args.workers > 1 and args.ros:
        p.error("--workers N > 1 runs the fast env: the --ros episodes share the one ROS graph")
    if args.ros and TRUE_MAP in args.policies:
        p.error("--ros with true-map: the reference runs in the fast env only (the ROS graph has no true map)")
    if args.address and args.workers == 1:
        p.error(f"--address {args.address} needs --workers N > 1 (with 1 the episodes run in this process)")
    from offload_nav.core.params import ConfigError, load_yaml
    from offload_nav.offload.diagnosis import DiagnosisConfig
    try:
        args.diagnosis_config = load_yaml(DiagnosisConfig, args.diagnosis) if args.diagnosis else DiagnosisConfig()
    except (ConfigError, OSError) as exc:
        p.error(f"--diagnosis: {exc}")
    return args


def policy_label(name: str) -> str:
    return Path(name).stem if name.endswith(".pt") else name


def episode_key(row: dict) -> tuple:
    return (row["split"], row["policy"], row["world"], str(row["seed"]))


def load_trajectories(path: Path, done: set) -> list[dict]:
    """The trajectory of every finished episode, once: an episode killed after its trajectory was
    written but before its row (the commit) is played again and written again; the last one counts."""
    if not path.exists():
        return []
    by_key = {}
    for line in open(path):
        t = json.loads(line)
        key = (t["split"], t["policy"], t["world_file"], str(t["seed"]))
        if key in done:
            by_key[key] = t
    return list(by_key.values())


def write_summary(out: Path, summary: list[dict], lines: list[str]) -> None:
    table, md = summary_tables(summary, lines)
    write_text_atomic(out / "summary.csv", table)
    write_text_atomic(out / "summary.md", md)


def plot_comparison(out: Path, summary: list[dict]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    panels = ("scan_computation", "cloud_queries", "time_to_goal", "success_rate")
    splits = sorted({s["split"] for s in summary})
    fig, axes = plt.subplots(len(splits), len(panels), figsize=(4 * len(panels), 3.5 * len(splits)), squeeze=False)
    for i, split in enumerate(splits):
        sel = [s for s in summary if s["split"] == split]
        names = [s["policy"] for s in sel]
        for j, m in enumerate(panels):
            ax = axes[i][j]
            ax.bar(range(len(sel)), [s[m] for s in sel], yerr=[s[m + "_se"] for s in sel], capsize=3,
                   color=["tab:blue" if n in DEFAULT_POLICIES else "tab:orange" for n in names])
            ax.set_xticks(range(len(sel)))
            ax.set_xticklabels(names, rotation=30, ha="right", fontsize=8)
            ax.set_title(f"{m} ({split})", fontsize=9)
    fig.tight_layout()
    save_figure_atomic(fig, out / "comparison.png", dpi=90)
    plt.close(fig)


def plot_trajectories(out: Path, trajectories: list[dict]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon
    from offload_nav.core.geometry import quat_to_matrix
    from offload_nav.core.paths import resolve
    from offload_nav.world import load_world
    from offload_nav.world.model import Box, Cylinder, Sphere
    for world_file in sorted({t["world_file"] for t in trajectories}):
        world = load_world(resolve(world_file, "worlds"))
        of_world = [t for t in trajectories if t["world_file"] == world_file]
        first_seed = min(t["seed"] for t in of_world)
        sel = [t for t in of_world if t["seed"] == first_seed]
        fig, ax = plt.subplots(figsize=(8, 6))
        for ob in world.obstacles:
            if isinstance(ob, Box):
                r = quat_to_matrix(ob.orientation)
                hx, hy = ob.size[0] / 2, ob.size[1] / 2
                pts = [(ob.center[0] + r[0][0] * a + r[0][1] * b, ob.center[1] + r[1][0] * a + r[1][1] * b)
                       for a, b in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))]
                ax.add_patch(Polygon(pts, color="0.4"))
            elif isinstance(ob, (Cylinder, Sphere)):
                ax.add_patch(Circle(ob.center[:2], ob.radius, color="0.4"))
        colors = plt.cm.tab10.colors
        for k, t in enumerate(sorted(sel, key=lambda t: t["policy"])):
            xy = np.asarray([(p[0], p[1]) for p in t["trajectory"]])
            if len(xy) == 0:
                continue
            ax.plot(xy[:, 0], xy[:, 1], color=colors[k % 10], lw=1.5,
                    label=f"{t['policy']} ({'ok' if t['success'] else 'failed'})")
            cloud = np.asarray([p[2] == mdp.CLOUD for p in t["trajectory"]])
            ax.scatter(xy[cloud, 0], xy[cloud, 1], s=12, color=colors[k % 10], marker="^")
        ax.plot(*world.start[:2], "bs", ms=8, label="start")
        ax.plot(*world.goal, "g*", ms=14, label="goal")
        if world.network is not None:
            ax.add_patch(Circle(world.network.access_point, world.network.range, fill=False, ls="--", color="m"))
        xmin, ymin, xmax, ymax = world.bounds
        ax.set_xlim(xmin, xmax)
        ax.set_ylim(ymin, ymax)
        ax.set_aspect("equal")
        ax.set_title(f"{world.name}: trajectories (triangles: cloud queries)")
        ax.legend(fontsize=7, loc="best")
        fig.tight_layout()
        name = f"trajectories_{Path(world_file).stem}.png"
        save_figure_atomic(fig, out / name, dpi=90)
        plt.close(fig)


def open_logs(out: Path) -> tuple[CsvLog, Path]:
    """episodes.csv (one row per finished episode: the commit) and trajectories.jsonl, with a line a
    kill left half-written cut off."""
    out.mkdir(parents=True, exist_ok=True)
    episodes_csv, traj_file = out / "episodes.csv", out / "trajectories.jsonl"
    if drop_torn_tail(traj_file):
        print(f"evaluate: {traj_file}: dropped a line left half-written by an interruption", file=sys.stderr)
    log = CsvLog(episodes_csv, EPISODE_FIELDS)
    if log.dropped:
        print(f"evaluate: {episodes_csv}: dropped a line left half-written by an interruption", file=sys.stderr)
    if log.migrated:
        print(f"evaluate: {episodes_csv}: written by an older version: added its missing columns (empty)",
              file=sys.stderr)
    return log, traj_file


def plan_jobs(args, policies: list) -> list[tuple]:
    """Every (split, world, network range, policy label, policy, seed) of the run, in order."""
    worlds = [("train", w, 0.0) for w in args.worlds] + (list(("held_out", w, r) for w, r in HELD_OUT)
                                                         if args.held_out else [])
    return [(split, world, net_range, label, policy, seed) for split, world, net_range in worlds
            for label, policy in policies for seed in range(args.seeds)]


class Committer:
    """Appends finished episodes (the trajectory first: the episode row is the commit that it is done)
    and shows the progress line."""

    def __init__(self, args, log: CsvLog, traj_file: Path, total: int):
        self.args, self.log, self.traj_file, self.total = args, log, traj_file, total
        self.t_start, self.played = time.monotonic(), 0

    def commit(self, count: int, row: dict, traj: dict, ep: dict) -> None:
        picture = row.pop("picture", None)
        if picture is not None:       # before the row: a resumed run plays an episode without its row again
            write_bytes_atomic(picture_path(self.traj_file.parent, row), picture)
        append_jsonl(self.traj_file, traj)
        self.log.append(row)
        self.played += 1
        if not self.args.quiet:
            eta = (time.monotonic() - self.t_start) / self.played * (self.total - count)
            sys.stderr.write(f"\r[{count}/{self.total}] evaluating {row['policy']} on the {row['split']} split: "
                             f"{row['world']} seed {row['seed']}: {'success' if ep['success'] else 'failed '} in "
                             f"{ep['sim_time']:.0f} s, {ep['cloud_queries']} queries; eta {eta / 60:.1f} min   ")
            sys.stderr.flush()

    def close(self) -> None:
        if not self.args.quiet:
            sys.stderr.write("\n")


def job_key(job: tuple) -> tuple:
    """The episode_key of a plan_jobs job."""
    split, world, _, label, _, seed = job
    return (split, label, world, str(seed))


def pending_jobs(jobs: list[tuple], log: CsvLog) -> list[tuple]:
    """The jobs not in episodes.csv yet."""
    done = {episode_key(r) for r in log.rows()}
    return [j for j in jobs if job_key(j) not in done]


def run_jobs(args, jobs: list[tuple], log: CsvLog, traj_file: Path) -> None:
    """Plays every job not in episodes.csv yet, in this process; each finished episode is appended."""
    todo = {job_key(j) for j in pending_jobs(jobs, log)}
    committer, envs = Committer(args, log, traj_file, len(jobs)), {}
    for count, (split, world, net_range, label, policy, seed) in enumerate(jobs, 1):
        if (split, label, world, str(seed)) not in todo:
            continue
        key = (world, net_range, policy.ranges, policy.map_source)
        if key not in envs:
            envs[key] = make_env(args, world, net_range, policy.ranges, policy.map_source)
        committer.commit(count, *play(envs[key], policy, (split, world, net_range, label, seed),
                                      args.diagnosis_config, not args.no_pictures))
    committer.close()
    for env in envs.values():
        env.close()


def _policy_from(name: str, blob: Optional[bytes]):
    """A worker's policy: a baseline by its name (its label), or a policy file's bytes (shipped by the parent, so a
    worker on another machine needs no copy of the file), written once per content to its temp dir."""
    from offload_nav.offload.baselines import make_policy
    if blob is None:
        return make_policy(name)
    import hashlib
    import tempfile
    path = Path(tempfile.gettempdir()) / "offload_nav_policies" / f"{hashlib.sha256(blob).hexdigest()}.pt"
    if not path.exists():
        write_bytes_atomic(path, blob)
    return make_policy(str(path))


# A worker's envs, kept between its tasks (most recently used last), as run_jobs keeps the serial run's:
# building one (the pybullet world, both SLAMs, the lidar's slice) costs about as much as a short
# episode, and an episode depends only on its seed, not on what the env played before.
_WORKER_ENVS: dict = {}
WORKER_ENVS_KEPT = 6


def _worker_env(options: dict, world: str, net_range: float, ranges, map_source: str = "slam"):
    key = (tuple(sorted(options.items())), world, net_range, ranges, map_source)
    env = _WORKER_ENVS.pop(key, None)
    if env is None:
        env = make_eval_env(options_world(world), net_range, ranges, map_source=map_source, **options)
    _WORKER_ENVS[key] = env
    while len(_WORKER_ENVS) > WORKER_ENVS_KEPT:
        _WORKER_ENVS.pop(next(iter(_WORKER_ENVS))).close()
    return key, env


def play_remote(options: dict, job: tuple, name: str, blob: Optional[bytes], diagnosis: Optional[dict] = None,
                pictures: bool = False):
    """A Ray task: one job's episode in the fast env of make_eval_env (the worker's own, kept
    for its next tasks; one that raised is closed and dropped); ``diagnosis`` the DiagnosisConfig's
    fields."""
    from offload_nav.core.params import from_mapping
    from offload_nav.offload.diagnosis import DiagnosisConfig
    from offload_nav.cli.ray_cluster import pin_threads
    pin_threads()
    policy = _policy_from(name, blob)
    split, world, net_range, _, _ = job
    key, env = _worker_env(options, world, net_range, policy.ranges, policy.map_source)
    try:
        return play(env, policy, job, from_mapping(DiagnosisConfig, diagnosis, "evaluate --diagnosis"), pictures)
    except BaseException:
        _WORKER_ENVS.pop(key, None)
        env.close()
        raise


def options_world(world: str) -> str:
    """A world file given relative to the cwd, made absolute (a worker's cwd may differ); a shipped
    world's name stays a name (each node resolves it in its own package)."""
    p = Path(world)
    return str(p.resolve()) if not p.is_absolute() and p.exists() else world


def run_jobs_parallel(args, jobs: list[tuple], log: CsvLog, traj_file: Path) -> None:
    """Plays every job not in episodes.csv yet as Ray tasks (--workers of them at a time, one episode
    each); the parent appends each episode as it finishes (ray.wait), in the order they finish."""
    from offload_nav.cli.ray_cluster import cluster_address, start
    todo = pending_jobs(jobs, log)
    if not todo:
        return
    ray, owned = start(args.workers, cluster_address(args.address))
    try:
        task = ray.remote(num_cpus=1, max_retries=3)(play_remote)
        options = {"max_episode_time": args.max_episode_time}
        blobs = {}
        for _, _, _, label, policy, _ in todo:
            path = getattr(policy, "path", None)
            if path is not None and label not in blobs:
                blobs[label] = ray.put(Path(path).read_bytes())
        committer, waiting, pending = Committer(args, log, traj_file, len(jobs)), list(todo), {}
        count = len(jobs) - len(todo)
        # twice the workers in flight: a worker never waits for the parent to hand it the next episode
        while waiting or pending:
            while waiting and len(pending) < 2 * args.workers:
                split, world, net_range, label, policy, seed = waiting.pop(0)
                ref = task.remote(options, (split, world, net_range, label, seed), label, blobs.get(label),
                                  to_dict(args.diagnosis_config), not args.no_pictures)
                pending[ref] = label
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                del pending[ref]
                count += 1
                committer.commit(count, *ray.get(ref))
        committer.close()
    finally:
        if owned:
            ray.shutdown()


def report(out: Path, log: CsvLog, traj_file: Path, jobs: Sequence[tuple] = ()) -> None:
    """summary.csv / summary.md (the thesis' ratios), comparison.png and trajectories_<world>.png.
    The rows in the order of ``jobs`` (the serial order: parallel workers finish in another), so the
    means add up in the same order; rows of other runs in the folder follow as they are."""
    order = {job_key(j): i for i, j in enumerate(jobs)}
    rows = sorted(log.rows(), key=lambda r: order.get(episode_key(r), len(order)))
    summary = summarise(rows)
    splits = sorted({s["split"] for s in summary}, key=lambda x: x != "train")
    write_summary(out, summary, [f"{split}: {line}" for split in splits for line in headline(summary, split)])
    plot_comparison(out, summary)
    trajectories = load_trajectories(traj_file, {episode_key(r) for r in rows})
    plot_trajectories(out, [t for t in trajectories if t["split"] == "train"])
    print((out / "summary.md").read_text())


def main(argv=None) -> int:
    args = parse_args(argv)
    from offload_nav.offload.baselines import make_policy
    out = Path(args.out)
    log, traj_file = open_logs(out)
    policies = [(policy_label(p), make_policy(p)) for p in args.policies]   # fail early on a bad file
    jobs = plan_jobs(args, policies)
    if args.workers > 1:
        from offload_nav.cli.ray_cluster import RayError, fail
        try:
            run_jobs_parallel(args, jobs, log, traj_file)
        except RayError as exc:
            return fail("evaluate", exc)
    else:
        run_jobs(args, jobs, log, traj_file)
    report(out, log, traj_file, jobs)
    return 0


def make_env(args, world: str, net_range: float, ranges=None, map_source: str = "slam"):
    """The env of one (world, network range) for a policy acting on ``ranges`` (and in ``map_source``:
    the true-map reference's is ``true``): with ``--ros`` the running graph's, else the fast env
    (:func:`offload_nav.offload.evaluation.make_eval_env`)."""
    if args.ros:
        from offload_nav.ros.ros_env import make_ros_env
        extra = {"ranges": list(ranges)} if ranges else {}
        return make_ros_env(world, "evaluate", **extra, **({"max_episode_time": args.max_episode_time}
                                                           if args.max_episode_time else {}))
    return make_eval_env(world, net_range, ranges, max_episode_time=args.max_episode_time, map_source=map_source)


if __name__ == "__main__":
    raise SystemExit(main())
