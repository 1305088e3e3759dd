#!/usr/bin/env python3
"""Learning from an operator's corrections: rounds of a scripted operator correcting the
policy in a condition it does badly in, each followed by a fine-tune on all corrections so far.

The operator (`offload_nav.offload.simulated_operator.EdgeOperator`): robot computation whenever the
policy would query the cloud outside the network's range or in its outer 10 % (s6 < 0.1), where a query
yields nothing. The condition: the evaluation's held-out worlds (out_of_range; dead_end and office with a
shrunken network range), where the shipped Double DQN keeps querying after the link is gone.

Round k (1 .. --rounds + 1): policy p_k (p_1 = the shipped one) plays --seeds episodes per held-out world
(fresh seeds each round) with the operator correcting; its corrections go to round_k.jsonl. Then
p_{k+1} = `train --init shipped --feedback round_1..k.jsonl` (Double DQN, --finetune-steps in the
training mixture OffloadNav-Mixed-v0: the RL loss keeps the training worlds' behaviour, the margin loss
learns the corrections). Round --rounds + 1 only measures the last fine-tune.

Prints (and writes bench/results/feedback.txt):
  corrections_round_<k>           corrections per episode in round k
  agreement_with_operator_before  share of round 1's decisions the operator left alone (shipped policy)
  agreement_with_operator_after   the same in the last round (the policy after the last fine-tune)
  success_before / _after         success in the condition without the operator (--eval-seeds per world)
  queries_link_down_before/_after cloud queries per episode made while the link was down, same episodes
  train_<metric>_before/_after    the training worlds (4 x --eval-seeds episodes), mean and standard error
  train_<metric>_within_se        |after - before| <= the larger standard error
Usage: python bench/feedback.py [--rounds 5] [--seeds 2] [--finetune-steps 1500] [--eval-seeds 3]
"""
import argparse
import os
import shutil
import sys
import tempfile
import time

from _common import PKG, RESULTS, report

from offload_nav.core.episode import run_episode
from offload_nav.offload.baselines import make_policy
from offload_nav.offload.corrections import CorrectionLog
from offload_nav.offload.env import ENV_IDS
from offload_nav.offload.evaluation import HELD_OUT, make_eval_env, mean_se
from offload_nav.offload.simulated_operator import EdgeOperator, OperatorInTheLoop

SHIPPED = str(PKG / "models" / "offload_ddqn.pt")
CONDITION = HELD_OUT                                          # evaluate --held-out's worlds and ranges
TRAIN_WORLDS = tuple(ENV_IDS["OffloadNav-Mixed-v0"]["worlds"])  # the shipped policy's training mixture
TRAIN_METRICS = ("success", "time_to_goal", "cloud_queries", "scan_computation", "collisions")


class Envs:
    """One env per (world, network range), made as evaluate makes them, reused across episodes."""

    def __init__(self):
        self.envs = {}

    def get(self, world: str, net_range: float):
        key = (world, net_range)
        if key not in self.envs:
            self.envs[key] = make_eval_env(world, net_range, diagnostics=False)
        return self.envs[key]

    def close(self):
        for env in self.envs.values():
            env.close()


def corrected_round(envs: Envs, policy, log_path: str, seeds: list[int]) -> dict:
    """Episodes of ``policy`` with the operator correcting it in every condition world; corrections to
    ``log_path``. Corrections and decisions per episode, and their totals."""
    log = CorrectionLog(log_path)
    corrections, decisions, per_episode = 0, 0, []
    for world, net_range in CONDITION:
        wrapped = OperatorInTheLoop(envs.get(world, net_range), EdgeOperator(), policy, log)
        for seed in seeds:
            run_episode(wrapped, policy, seed)
            corrections += wrapped.corrections
            decisions += wrapped.decisions
            per_episode.append(wrapped.corrections)
    return {"corrections": corrections, "decisions": decisions, "episodes": len(per_episode),
            "per_episode": per_episode}


def fine_tune(out: str, logs: list[str], steps: int, seed: int) -> str:
    """`train --init shipped --feedback logs` into ``out``; the new policy file."""
    from offload_nav.cli import train
    argv = ["--algo", "ddqn", "--env", "OffloadNav-Mixed-v0", "--steps", str(steps), "--seed", str(seed),
            "--out", out, "--no-resume", "--quiet", "--init", SHIPPED, "--feedback", *logs]
    if train.main(argv) != 0:
        raise SystemExit(f"feedback bench: train {' '.join(argv)} failed")
    return os.path.join(out, "policy.pt")


def alone(envs: Envs, policy, worlds, seeds: list[int]) -> list[dict]:
    """Episode summaries of ``policy`` by itself (no operator)."""
    return [run_episode(envs.get(world, net_range), policy, seed).summary
            for world, net_range in worlds for seed in seeds]


def metric(summaries: list[dict], key: str) -> list:
    """``key`` per episode (None where it has none: time to goal of a failure), as evaluate averages it."""
    return [None if s.get(key) is None else float(s[key]) for s in summaries]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--seeds", type=int, default=2, help="episodes per condition world and round")
    p.add_argument("--finetune-steps", type=int, default=1500)
    p.add_argument("--eval-seeds", type=int, default=3, help="episodes per world of the before/after figures")
    p.add_argument("--keep", default=None, help="keep the logs and policies in this folder")
    args = p.parse_args()
    work = args.keep or tempfile.mkdtemp(prefix="feedback_bench_")
    os.makedirs(work, exist_ok=True)
    t0 = time.monotonic()
    envs = Envs()
    condition = ", ".join(f"{w} (network range {r or 'as in the world'})" for w, r in CONDITION)
    figures, notes = {}, [f"operator: robot computation when the policy queries at s6 < "
                          f"{EdgeOperator().config.min_edge:g}; condition: {condition}"]
    shipped = make_policy(SHIPPED)
    policy, logs, rounds = shipped, [], []
    for k in range(1, args.rounds + 2):
        log = os.path.join(work, f"round_{k}.jsonl")
        if os.path.exists(log):
            os.remove(log)
        r = corrected_round(envs, policy, log, [1000 * k + j for j in range(args.seeds)])
        rounds.append(r)
        print(f"round {k}: {r['corrections']} corrections in {r['episodes']} episodes "
              f"({r['corrections'] / r['episodes']:.2f} per episode, per episode {r['per_episode']}); "
              f"{time.monotonic() - t0:.0f} s", file=sys.stderr, flush=True)
        if k > args.rounds:
            break
        if r["corrections"]:
            logs.append(log)
        if logs:
            policy = make_policy(fine_tune(os.path.join(work, f"policy_{k + 1}"), list(logs),
                                           args.finetune_steps, seed=k))
    final = policy
    for k, r in enumerate(rounds, 1):
        figures[f"corrections_round_{k}"] = round(r["corrections"] / r["episodes"], 3)
    first, last = rounds[0], rounds[-1]
    figures["corrections_ratio_5_to_1"] = (round(rounds[min(5, len(rounds)) - 1]["corrections"] /
                                                 first["corrections"], 3) if first["corrections"] else None)
    figures["agreement_with_operator_before"] = round(1 - first["corrections"] / first["decisions"], 4)
    figures["agreement_with_operator_after"] = round(1 - last["corrections"] / last["decisions"], 4)

    eval_seeds = list(range(args.eval_seeds))
    for label, pol in (("before", shipped), ("after", final)):
        cond = alone(envs, pol, CONDITION, eval_seeds)
        figures[f"success_{label}"] = round(mean_se(metric(cond, "success"))[0], 3)
        figures[f"queries_link_down_{label}"] = round(mean_se(metric(cond, "cloud_queries_link_down"))[0], 2)
        figures[f"queries_{label}"] = round(mean_se(metric(cond, "cloud_queries"))[0], 2)
    train_sets = {label: alone(envs, pol, [(w, 0.0) for w in TRAIN_WORLDS], eval_seeds)
                  for label, pol in (("before", shipped), ("after", final))}
    for key in TRAIN_METRICS:
        (mb, sb), (ma, sa) = (mean_se(metric(train_sets[x], key)) for x in ("before", "after"))
        figures[f"train_{key}_before"] = f"{mb:.4g} +- {sb:.2g}"
        figures[f"train_{key}_after"] = f"{ma:.4g} +- {sa:.2g}"
        figures[f"train_{key}_within_se"] = abs(ma - mb) <= max(sa, sb) + 1e-12
    figures["wall_s"] = round(time.monotonic() - t0, 1)
    envs.close()
    if args.keep is None:
        shutil.rmtree(work, ignore_errors=True)
    report("feedback", figures, notes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
