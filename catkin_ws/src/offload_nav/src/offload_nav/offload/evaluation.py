"""Evaluating offloading policies, as ``evaluate``, ``sweep`` and the benches do: the fast env of one
(world, network range), one episode's row, and the statistics and summary table over episodes (mean and
standard error per policy and split, the thesis' ratios). The CLIs add argument parsing, progress,
files and plots."""
from __future__ import annotations

import csv
import io
import math
import time
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from offload_nav.core.episode import run_episode
from offload_nav.core.png import encode_png
from offload_nav.offload import mdp
from offload_nav.offload.baselines import REFERENCES, TrueMap
from offload_nav.offload.diagnosis import DiagnosisConfig, diagnose, render_episode

TRUE_MAP = TrueMap.name

METRICS = ("success_rate", "time_to_goal", "path_length", "collisions", "cloud_queries", "bytes_offloaded",
           "scan_computation", "energy_j")
EPISODE_FIELDS = ("split", "policy", "world", "seed", "success", "time_to_goal", "path_length", "collisions",
                  "cloud_queries", "bytes_offloaded", "scan_computation", "energy_j", "robot_slam_cpu_s",
                  "steps", "sim_time", "final_goal_distance", "nav_reason", "wall_s", "reason", "reason_detail")
DEFAULT_POLICIES = ("all-robot", "all-cloud", "oracle", "oracle-range", "heuristic")
# the thesis' figures: learned computation / all-cloud about 1/3, / its oracle (ours: oracle-range) about 1/2
THESIS_RATIOS = (("all-cloud", "about 1/3"), ("oracle-range", "about 1/2, the thesis' comparison"),
                 ("oracle", "binary oracle, not the thesis'"))
# held-out: a world never trained on, and the training worlds with a shrunken network range
HELD_OUT = (("out_of_range.yaml", 0.0), ("dead_end.yaml", 9.0), ("office.yaml", 8.0))


def make_eval_env(world: str, net_range: float, ranges=None, priority: Optional[str] = None,
                  max_episode_time: Optional[float] = None, map_source: str = "slam",
                  diagnostics: bool = True):
    """The fast env of one (world, network range) for a policy acting on ``ranges`` (None: the thesis'
    two); ``priority``: the reward preset of the returns (None: RewardConfig's default; the figures of
    episodes.csv do not depend on it); ``max_episode_time`` None or 0: the env's default;
    ``map_source``: the policy's (``true`` for the true-map reference); ``diagnostics``: keep the
    per-step records of the episode reasons (a plan per step)."""
    from offload_nav.offload.env import EnvConfig, OffloadNavEnv
    kw = {"worlds": [world], "network_range": net_range, "map_source": map_source,
          **({"ranges": list(ranges)} if ranges else {})}
    if max_episode_time:
        kw["max_episode_time"] = max_episode_time
    reward = {"reward": mdp.RewardConfig(priority=priority)} if priority else {}
    return OffloadNavEnv(EnvConfig(**kw), diagnostics=diagnostics, **reward)


def play(env, policy, job: tuple, diagnosis: Optional[DiagnosisConfig] = None, pictures: bool = False):
    """One job's episode (``job``: split, world, network range, policy label, seed): its episodes.csv
    row (with its ``reason``: :func:`offload_nav.offload.diagnosis.diagnose` on the env's per-step
    records when it keeps them), its trajectories.jsonl record (with those records) and the env's
    summary. The row also has the episode's return (``episode_return``, for sweep; episodes.csv leaves
    it out) and, with ``pictures``, the PNG bytes of an episode whose reason is not ``ok``
    (``picture``, else None)."""
    split, world, _, label, seed = job
    t0 = time.monotonic()
    result = run_episode(env, policy, seed)
    ep = result.summary
    recorder = getattr(env, "recorder", None)
    records = recorder.records if recorder is not None else []
    diag = diagnose(ep, records, diagnosis, recorder.reference_time if recorder is not None else math.nan)
    row = {k: ep.get(k) for k in EPISODE_FIELDS}
    row.update(split=split, policy=label, world=world, seed=seed, wall_s=round(time.monotonic() - t0, 2),
               episode_return=result.episode_return, reason=diag.reason, reason_detail=diag.detail, picture=None)
    traj = {"split": split, "policy": label, "world_file": world, "seed": seed,
            "success": bool(ep["success"]), "trajectory": result.trajectory, "diagnosis": diag.as_dict(),
            "steps": records}
    if pictures and diag.reason != "ok" and recorder is not None and recorder.snapshot is not None:
        title = f"{label} {Path(world).stem} seed {seed}: {diag.reason}"
        row["picture"] = encode_png(render_episode(recorder.snapshot, records, recorder.goal_map, title))
    return row, traj, ep


def picture_path(out: Path, row: dict) -> Path:
    """Where evaluate writes an episode's picture: ``episodes/<policy>_<world>_<seed>.png`` (a split
    other than train is a prefix: the held-out split replays training worlds)."""
    prefix = "" if row["split"] == "train" else f"{row['split']}_"
    return Path(out) / "episodes" / f"{prefix}{row['policy']}_{Path(str(row['world'])).stem}_{row['seed']}.png"


# --- statistics ----------------------------------------------------------------------------------

def mean_se(values) -> tuple[float, float]:
    """Mean and standard error of the values that are not None or NaN (NaN, NaN when none is)."""
    v = np.asarray([x for x in values if x is not None and not math.isnan(x)], dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    se = float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else 0.0
    return float(v.mean()), se


def summarise(rows: list[dict]) -> list[dict]:
    """Per (split, policy) of the episode rows: the episode count and each metric's mean and standard
    error (``<metric>_se``); time to goal over the successful episodes (an empty field is none)."""
    out = []
    keys = sorted({(r["split"], r["policy"]) for r in rows}, key=lambda k: (k[0], k[1]))
    for split, policy in keys:
        sel = [r for r in rows if r["split"] == split and r["policy"] == policy]
        s = {"split": split, "policy": policy, "episodes": len(sel)}
        for m in METRICS:
            if m == "success_rate":
                vals = [1.0 if str(r["success"]) == "True" else 0.0 for r in sel]
            else:
                vals = [float(r[m]) if r[m] not in ("", None) else math.nan for r in sel]
            s[m], s[m + "_se"] = mean_se(vals)
        out.append(s)
    return out


def headline(summary: list[dict], split: str = "train") -> list[str]:
    """The thesis' ratios: learned policy computation / all-cloud (about 1/3) and / the oracle (about
    1/2; the thesis' oracle is our oracle-range), and / the binary oracle; with the true-map reference,
    each policy's time to goal over its."""
    by = {s["policy"]: s for s in summary if s["split"] == split}
    lines = []
    floor = by.get(TRUE_MAP)
    if floor is not None and floor["time_to_goal"] > 0:
        for p, s in by.items():
            if p != TRUE_MAP and not math.isnan(s["time_to_goal"]):
                lines.append(f"{p}: time to goal / true-map = {s['time_to_goal'] / floor['time_to_goal']:.2f} "
                             f"(the time any map could give; success {s['success_rate']:.2f} vs "
                             f"{floor['success_rate']:.2f})")
    learned = [p for p in by if p not in DEFAULT_POLICIES and p not in REFERENCES]
    for p in learned:
        for ref, thesis in THESIS_RATIOS:
            if ref in by and by[ref]["scan_computation"] > 0:
                lines.append(f"{p}: scan computation / {ref} = {by[p]['scan_computation'] / by[ref]['scan_computation']:.2f}"
                             f" (thesis: {thesis}); time to goal / {ref} = "
                             f"{by[p]['time_to_goal'] / by[ref]['time_to_goal']:.2f}; success {by[p]['success_rate']:.2f}"
                             f" vs {by[ref]['success_rate']:.2f}")
    return lines


# --- the summary table ---------------------------------------------------------------------------

def table_csv(rows: list[dict], fields: Sequence[str]) -> str:
    """The rows as CSV text, ``fields`` only, with a header."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(fields))
    w.writeheader()
    w.writerows({k: r[k] for k in fields} for r in rows)
    return buf.getvalue()


def table_markdown(rows: list[dict], head: Sequence[str], cells: Callable[[dict], Sequence],
                   metrics: Sequence[str]) -> list[str]:
    """A markdown table's lines: the ``head`` columns (a row's cells: ``cells(row)``), then each
    metric as ``mean ± standard error``."""
    md = ["| " + " | ".join(head) + " | " + " | ".join(metrics) + " |",
          "|" + "---|" * len(head) + "---|" * len(metrics)]
    for r in rows:
        md.append("| " + " | ".join(str(c) for c in cells(r)) + " | " +
                  " | ".join(f"{r[m]:.3g} ± {r[m + '_se']:.2g}" for m in metrics) + " |")
    return md


SUMMARY_FIELDS = ("split", "policy", "episodes") + tuple(x for m in METRICS for x in (m, m + "_se"))


def summary_tables(summary: list[dict], lines: Sequence[str]) -> tuple[str, str]:
    """evaluate's summary.csv and summary.md (the offloading policies' table, the references' apart,
    then ``lines``: the headline ratios)."""
    policies = [s for s in summary if s["policy"] not in REFERENCES]
    references = [s for s in summary if s["policy"] in REFERENCES]
    md = table_markdown(policies, ("split", "policy", "episodes"),
                        lambda s: (s["split"], s["policy"], s["episodes"]), METRICS) if policies else []
    if references:
        md += ["", "Reference, not an offloading policy (true-map: the world's exact map, no SLAM, no offloading):",
               ""]
        md += table_markdown(references, ("split", "reference", "episodes"),
                             lambda s: (s["split"], s["policy"], s["episodes"]), METRICS)
    md += ["", "mean ± standard error per episode; time to goal over successful episodes only.", ""]
    md += [f"- {line}" for line in lines]
    return table_csv(summary, SUMMARY_FIELDS), "\n".join(md) + "\n"
