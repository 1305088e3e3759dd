"""``rosrun offload_nav train``: trains an offloading policy in the fast env (no ROS needed).

    train --algo ddqn --priority balance --env OffloadNav-DeadEnd-v0 --steps 3000 --seed 0 --out results/train/ddqn

Writes to ``--out``: ``episodes.csv`` (one row per episode, appended as it ends), ``reward_curve.png``
(episode return and its moving average, like the thesis' figures 3.3-3.5), ``checkpoint.pt``
(atomic; an interrupted run started again with the same arguments resumes from it), ``policy.pt``
(the final weights, loaded with ``torch.load(weights_only=True)``), ``policy.ts`` (TorchScript, for the
robot) and ``run.json`` (the arguments and the command line). TensorBoard scalars too when the
``tensorboard`` package is installed.

A run that cannot learn is refused (exit 2): DQN's first gradient step comes once its replay buffer
holds ``learning_starts`` transitions (config/dqn.yaml, 1000; the warm start's count), PPO's first
update after a full rollout of ``n_steps`` (config/ppo.yaml, 512), so a shorter ``--steps`` would end
with the initial weights. ``--allow-untrained`` runs it anyway (the warm start alone, a smoke test):
it warns and writes ``policy.pt`` with ``"untrained": true`` in its metadata. A run that still ended
without an update without that flag writes ``policy.untrained.pt`` / ``policy.untrained.ts`` instead
and exits 1. A run started again says that it resumed and from which step; one whose checkpoint is
finished says so and exits 0 without training again.

``--envs N`` collects the experience with N envs at once, each in its own process (gymnasium's
AsyncVectorEnv; env i seeded with --seed + i, every episode reseeded from the trainer's generator as
with one env); the updates stay in this process. ``--envs 1`` (the default) steps one env in this
process, exactly as before. A resumed N-env run starts fresh episodes in all its envs.

``--feedback LOG [LOG ...]`` learns from an operator's corrections (the offload agent's corrections
logs): DQN / Double DQN add DQfD's large-margin loss on the corrected states to the TD loss (and replay
the corrected steps whose outcome was logged), PPO a behaviour-cloning term; ``--init POLICY.pt``
starts from a policy file's weights (DQN: little exploration, no warm start; PPO: the actor, the
critic fresh). Either works alone; config/feedback.yaml holds the parameters. A log made for another
state or action set is refused, naming file and line.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Optional

from offload_nav.core.file_io import CsvLog, save_figure_atomic, write_text_atomic
from offload_nav.core.params import ConfigError
from offload_nav.core.vector_env import MAX_ENVS
from offload_nav.offload import mdp

ALGOS = ("dqn", "ddqn", "ppo")


def parse_args(argv=None):
    from offload_nav.offload.env import ENV_IDS
    p = argparse.ArgumentParser(prog="train", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algo", choices=ALGOS, default="ddqn", help="dqn, ddqn (Double DQN) or ppo")
    p.add_argument("--priority", choices=tuple(mdp.PRIORITY_PRESETS), default="balance",
                   help="reward weight preset (the thesis' NavigationEnvROS priority)")
    p.add_argument("--env", default="OffloadNav-DeadEnd-v0", choices=tuple(ENV_IDS), help="registered env id")
    p.add_argument("--worlds", nargs="+", help="world files instead of the env id's")
    p.add_argument("--ranges", nargs="+", type=float, help="scan ranges, m, one action each, instead of the "
                   "env id's (e.g. 0.6 1.2 4 12: within 1.2 m on board, longer ones cloud queries)")
    p.add_argument("--steps", type=int, default=3000, help="env steps (decisions) to train for")
    p.add_argument("--seed", type=int, default=0, help="seed of the networks, exploration and env resets "
                   "(the same seed and arguments give the same weights)")
    p.add_argument("--envs", type=int, default=1, help=f"envs collecting experience in parallel, one process "
                   f"each (1 to {MAX_ENVS}; about one per core); env i is seeded with --seed + i. 1: one env "
                   "in this process, as without the flag. Resuming an N-env run starts fresh episodes")
    p.add_argument("--max-episode-time", type=float, default=None, help="sim seconds per episode")
    p.add_argument("--random-start-goal", action="store_true", help="random start and goal each episode")
    p.add_argument("--warm-start", type=int, default=None, help="DQN: heuristic episodes in the buffer first "
                   "(default: dqn.yaml's warm_start_episodes, 5)")
    p.add_argument("--checkpoint-interval", type=int, default=None, help="steps between checkpoints "
                   "(default: the algorithm yaml's checkpoint_interval, 500)")
    p.add_argument("--feedback", nargs="+", metavar="LOG", help="operator corrections logs (JSONL) to learn "
                   "from: DQN's large-margin loss / PPO's behaviour cloning on the corrected states, added to "
                   "the RL loss (config/feedback.yaml)")
    p.add_argument("--init", metavar="POLICY.pt", help="start from this policy file's weights (fine-tune; a "
                   "shipped one by name, e.g. offload_ddqn.pt): DQN explores little and skips the warm start; "
                   "PPO's critic starts fresh")
    p.add_argument("--out", default=None, help="output folder (default results/train/<algo>_<priority>_s<seed>)")
    p.add_argument("--no-resume", action="store_true", help="start afresh even if a checkpoint exists")
    p.add_argument("--allow-untrained", action="store_true", help="run even when --steps ends before the "
                   "first update (DQN: learning_starts, PPO: n_steps), e.g. for the warm start alone; the "
                   "policy's metadata then says untrained")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    if args.steps < 1:
        p.error("--steps must be >= 1")
    if not 1 <= args.envs <= MAX_ENVS:
        p.error(f"--envs must be 1 to {MAX_ENVS} (processes collecting experience), got {args.envs}")
    if args.init:   # a shipped policy by name (offload_ddqn.pt), as the agent node and evaluate find it
        from offload_nav.core.paths import resolve
        args.init = str(resolve(args.init, "models"))
    if args.out is None:
        args.out = os.path.join("results", "train", f"{args.algo}_{args.priority}_s{args.seed}")
    return args


class Progress:
    """A one-line progress bar: steps, episodes, last and mean return, epsilon, speed."""

    def __init__(self, total: int, quiet: bool = False):
        self.total, self.quiet = total, quiet
        self.t0 = time.monotonic()
        self.returns: list[float] = []

    def update(self, info) -> None:
        self.returns.append(info.episode_return)
        if self.quiet:
            return
        done = info.global_step if info.phase == "train" else 0
        frac = min(1.0, done / self.total)
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        recent = self.returns[-10:]
        eps = "" if info.epsilon is None else f" eps {info.epsilon:.2f}"
        rate = done / max(1e-9, time.monotonic() - self.t0)
        sys.stderr.write(f"\r[{bar}] {done}/{self.total} {info.phase} ep {info.episode} return "
                         f"{info.episode_return:8.2f} (mean10 {sum(recent) / len(recent):8.2f}){eps} "
                         f"{rate:5.1f} steps/s ")
        sys.stderr.flush()

    def close(self) -> None:
        if not self.quiet:
            sys.stderr.write("\n")


class EpisodeLog:
    """episodes.csv, appended and flushed per episode so an interruption loses nothing finished.

    On a resume the rows the checkpoint does not cover (episodes after it, which the resumed run plays
    again, and a line torn by a kill) are dropped first, so every episode appears exactly once."""
    FIELDS = ("phase", "episode", "episode_return", "length", "global_step", "epsilon", "loss", "success",
              "time_to_goal", "cloud_queries", "scan_computation", "collisions", "world")

    def __init__(self, path: Path, resume_counters: Optional[dict]):
        covered = {"warm_start": int((resume_counters or {}).get("warm_episodes", 0)),
                   "train": int((resume_counters or {}).get("episodes", 0))}

        def kept(r: dict) -> bool:
            return r.get("phase") in covered and r.get("episode", "").isdigit() \
                and int(r["episode"]) < covered[r["phase"]]
        self.log = CsvLog(path, self.FIELDS, keep=kept, fresh=resume_counters is None)
        self.path, self.dropped = path, self.log.dropped

    def write(self, info) -> dict:
        ep = info.info.get("episode", {})
        row = {"phase": info.phase, "episode": info.episode, "episode_return": info.episode_return,
               "length": info.length, "global_step": info.global_step, "epsilon": info.epsilon,
               "loss": info.loss, "success": ep.get("success"), "time_to_goal": ep.get("time_to_goal"),
               "cloud_queries": ep.get("cloud_queries"), "scan_computation": ep.get("scan_computation"),
               "collisions": ep.get("collisions"), "world": ep.get("world")}
        self.log.append(row)
        return row


def read_returns(path: Path) -> list[tuple[str, float]]:
    with open(path, newline="") as fh:
        return [(r["phase"], float(r["episode_return"])) for r in csv.DictReader(fh)]


def plot_reward_curve(csv_path: Path, png_path: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = read_returns(csv_path)
    if not rows:
        return
    fig, ax = plt.subplots(figsize=(7, 4))
    warm = [r for ph, r in rows if ph == "warm_start"]
    train = [r for ph, r in rows if ph == "train"]
    if warm:
        ax.plot(range(len(warm)), warm, "o", color="tab:gray", label="warm start (heuristic)")
    xs = range(len(warm), len(warm) + len(train))
    ax.plot(xs, train, color="tab:blue", alpha=0.5, label="episode return")
    if len(train) >= 2:
        k = max(2, min(10, len(train) // 3))
        avg = [sum(train[max(0, i - k + 1):i + 1]) / len(train[max(0, i - k + 1):i + 1]) for i in range(len(train))]
        ax.plot(xs, avg, color="tab:red", label=f"moving average ({k})")
    ax.set_xlabel("episode")
    ax.set_ylabel("return")
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    save_figure_atomic(fig, png_path, dpi=100)
    plt.close(fig)


def make_training_env(args):
    """The training env of the command line: --env with --worlds / --max-episode-time /
    --random-start-goal, the reward of --priority, seeded by --seed."""
    from offload_nav.offload.env import make_env
    overrides = {}
    if args.worlds:
        overrides["worlds"] = list(args.worlds)
    if args.ranges:
        overrides["ranges"] = list(args.ranges)
    if args.max_episode_time:
        overrides["max_episode_time"] = args.max_episode_time
    if args.random_start_goal:
        overrides["random_start_goal"] = True
    return make_env(args.env, reward=mdp.RewardConfig(priority=args.priority), seed=args.seed, **overrides)


def make_worker_env(args, index: int):
    """Env ``index`` of an --envs run, built in its own process (a top-level function, so that
    ``functools.partial(make_worker_env, args, index)`` pickles): the training env, seeded --seed + index."""
    return make_training_env(argparse.Namespace(**{**vars(args), "seed": args.seed + index}))


def make_training_envs(args):
    """The --envs envs as one vector env (autoreset off: the trainers reset and seed every episode)."""
    import functools
    from offload_nav.core.vector_env import make_vector_env
    return make_vector_env([functools.partial(make_worker_env, args, i) for i in range(args.envs)])


def peek_checkpoint(out: Path) -> Optional[dict]:
    """The checkpoint in ``out`` (its counters, total_steps, finished flag; CheckpointError when it is
    unreadable), None when there is none. The trainer checks it belongs to this run."""
    if not (out / "checkpoint.pt").exists():
        return None
    from offload_nav.agents.checkpoint import load_checkpoint
    ckpt = load_checkpoint(out / "checkpoint.pt")
    return {"counters": dict(ckpt.get("counters", {})), "total_steps": ckpt.get("total_steps"),
            "finished": bool(ckpt.get("finished")), "algorithm": ckpt.get("algorithm")}


def open_episode_log(out: Path, peeked: Optional[dict]) -> EpisodeLog:
    """episodes.csv, cut back to the episodes the checkpoint (``peeked``) covers when resuming."""
    log = EpisodeLog(out / "episodes.csv", peeked["counters"] if peeked is not None else None)
    if log.dropped:
        print(f"train: {log.dropped} episode row(s) after the checkpoint dropped from episodes.csv (they are "
              "played again)", file=sys.stderr)
    return log


def tensorboard_writer(out: Path):
    """A TensorBoard SummaryWriter in out/tensorboard, or None when tensorboard is not installed."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    return SummaryWriter(str(out / "tensorboard"))


def read_feedback(args, env):
    """The corrections of --feedback, checked against the env's state and actions (None without it);
    CorrectionLogError naming file and line when a log does not fit."""
    if not args.feedback:
        return None
    from offload_nav.agents.common import observation_names_of
    from offload_nav.offload.corrections import CorrectionLogError, read_corrections
    size = int(env.observation_space.shape[0])
    feedback = read_corrections(args.feedback, state_size=size, n_actions=int(env.action_space.n),
                                state_names=observation_names_of(env, size) or mdp.STATE_NAMES)
    if not feedback:
        raise CorrectionLogError(f"--feedback {' '.join(args.feedback)}: no corrections in the log(s)")
    return feedback


def check_init(args, env) -> None:
    """PolicyFileError, before anything is written, when --init does not fit the env or the algorithm's
    config (the trainer checks it again)."""
    if not args.init:
        return
    from offload_nav.agents import dqn, ppo
    from offload_nav.agents.common import observation_names_of
    from offload_nav.agents.feedback import load_init_policy
    from offload_nav.core.params import load_yaml
    from offload_nav.core.paths import package_dir
    config_dir = package_dir() / "config"
    if args.algo == "ppo":
        hidden, output = load_yaml(ppo.PPOConfig, config_dir / "ppo.yaml").actor_hidden, "logits"
    else:
        hidden, output = load_yaml(dqn.DQNConfig, config_dir / "dqn.yaml").hidden, "q_values"
    size = int(env.observation_space.shape[0])
    load_init_policy(args.init, obs_size=size, n_actions=int(env.action_space.n), output=output, hidden=hidden,
                     observation_names=observation_names_of(env, size) or mdp.STATE_NAMES)


def trainer_config(args):
    """--algo's config as the trainer gets it: config/dqn.yaml or config/ppo.yaml with --seed,
    --checkpoint-interval, --warm-start and (DQN) --algo's target."""
    from offload_nav.agents import dqn, ppo
    from offload_nav.core.params import load_yaml
    from offload_nav.core.paths import package_dir
    config_dir = package_dir() / "config"
    interval = {"checkpoint_interval": args.checkpoint_interval} if args.checkpoint_interval else {}
    if args.algo in ("dqn", "ddqn"):
        cfg = load_yaml(dqn.DQNConfig, config_dir / "dqn.yaml")
        return replace(cfg, double=args.algo == "ddqn", seed=args.seed, **interval,
                       **({"warm_start_episodes": args.warm_start} if args.warm_start is not None else {}))
    return replace(load_yaml(ppo.PPOConfig, config_dir / "ppo.yaml"), seed=args.seed, **interval)


def feedback_config():
    from offload_nav.agents.feedback import FeedbackConfig
    from offload_nav.core.params import load_yaml
    from offload_nav.core.paths import package_dir
    return load_yaml(FeedbackConfig, package_dir() / "config" / "feedback.yaml")


def first_update(args, cfg) -> Optional[tuple[int, str]]:
    """The --steps the run needs for its first update and why; None when it learns before its first
    env step (pre-training on --feedback's corrections)."""
    if args.feedback and feedback_config().pretrain_steps > 0:
        return None
    if args.algo == "ppo":
        steps = -(-cfg.n_steps // args.envs) * args.envs    # a rollout is ceil(n_steps / N) steps of each env
        return steps, (f"PPO's first update comes after a full rollout of n_steps = {cfg.n_steps} "
                       "(config/ppo.yaml)" + (f", {steps} env steps with --envs {args.envs}"
                                              if steps != cfg.n_steps else ""))
    warm = "" if args.init or not cfg.warm_start_episodes else \
        f"; the warm start's {cfg.warm_start_episodes} episode(s) add their steps"
    return cfg.learning_starts, (f"DQN's first gradient step comes once its replay buffer holds "
                                 f"learning_starts = {cfg.learning_starts} transitions (config/dqn.yaml{warm})")


def run_trainer(args, env, out: Path, on_episode, resume: bool, envs=None, feedback=None):
    """Trains --algo for --steps with :func:`trainer_config` (and config/feedback.yaml with ``feedback``
    or --init); returns the agent, its ``outcome`` saying what the run did.
    ``envs``: the vector env of --envs > 1 (``env`` then only plays DQN's warm-start episodes)."""
    from offload_nav.agents import dqn, ppo
    from offload_nav.offload.baselines import Heuristic, HeuristicConfig
    cfg = trainer_config(args)
    # without --feedback / --init the trainers are called as before them
    learning = {} if feedback is None and not args.init else {
        "feedback": feedback, "init_policy": args.init, "feedback_config": feedback_config()}
    if args.algo in ("dqn", "ddqn"):
        # several ranges: the heuristic queries the cloud at the longest
        heuristic = Heuristic(HeuristicConfig(cloud_action=int(env.action_space.n) - 1))
        return dqn.train(envs if envs is not None else env, args.steps, cfg, callback=on_episode,
                         checkpoint_dir=out, warm_start_policy=heuristic, resume=resume, warm_start_env=env,
                         **learning)
    return ppo.train(envs if envs is not None else env, args.steps, cfg, callback=on_episode,
                     checkpoint_dir=out, resume=resume, **learning)


def feedback_record(args, feedback) -> dict:
    """What run.json and the policy's metadata say about --feedback / --init (nothing without them)."""
    if not args.feedback and not args.init:
        return {}
    return {"feedback": list(args.feedback or []), "feedback_corrections": len(feedback or []),
            "feedback_transitions": sum(f.has_transition for f in feedback or []),
            "init_policy": args.init}


def policy_stem(args, agent) -> str:
    """"policy", or "policy.untrained" for a run that made no update without --allow-untrained."""
    return "policy.untrained" if agent.outcome.updates == 0 and not args.allow_untrained else "policy"


def save_results(args, agent, env, out: Path, minutes: float, command: str, learning: Optional[dict] = None) -> None:
    """<stem>.pt (weights-only, with the run's metadata: the env's scan ranges when it has more than the
    thesis' two actions; the --feedback logs, their counts and the --init file when given; whether the
    run made no update), <stem>.ts (TorchScript), reward_curve.png; <stem> of :func:`policy_stem`."""
    from offload_nav.agents.policy_io import export_torchscript, save_policy
    stem = policy_stem(args, agent)
    meta = {"algo": args.algo, "priority": args.priority, "env": args.env, "steps": args.steps,
            "seed": args.seed, "envs": args.envs, "train_minutes": round(minutes, 2), "command": command,
            "untrained": agent.outcome.updates == 0, **(learning or {})}
    actions = env.unwrapped.actions
    if not actions.is_default:
        meta["ranges"] = list(actions.ranges)
    save_policy(out / f"{stem}.pt", agent, observation_names=mdp.STATE_NAMES, extra=meta)
    export_torchscript(out / f"{stem}.ts", agent, observation_names=mdp.STATE_NAMES)
    plot_reward_curve(out / "episodes.csv", out / "reward_curve.png", f"{args.algo} ({args.priority})")


def refuse_short_run(args) -> Optional[str]:
    """Why --steps cannot reach the first update (None when it can, or with --allow-untrained)."""
    if args.allow_untrained:
        return None
    need = first_update(args, trainer_config(args))
    if need is None or args.steps >= need[0]:
        return None
    return (f"--steps {args.steps} is below {need[0]}: {need[1]}, so this run would end with its initial "
            f"weights. Train for --steps {need[0]} or more, or pass --allow-untrained to run it anyway "
            "(e.g. for the warm start alone)")


def resume_note(args, out: Path, peeked: Optional[dict]) -> Optional[str]:
    """What a run started again is about to do, before it does it (None: a fresh run)."""
    if peeked is None or peeked["total_steps"] != args.steps or peeked["finished"]:
        return None     # another run's checkpoint: the trainer says why it refuses it; a finished one: after
    c = peeked["counters"]
    return (f"train: resuming from {out / 'checkpoint.pt'} at step {c.get('global_step', 0)} of {args.steps} "
            f"(episode {c.get('episodes', 0)}; --no-resume starts afresh)")


def untrained_note(args, agent, stem: str) -> str:
    need = first_update(args, trainer_config(args))
    why = f" ({need[1]})" if need is not None else ""
    return (f"train: warning: no update in {agent.outcome.global_step} steps{why}: {stem}.pt holds the "
            f"{'--init policy' if args.init else 'initial'} weights, untrained")


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        refused = refuse_short_run(args)
    except ConfigError as exc:
        print(f"train: {exc}", file=sys.stderr)
        return 2
    if refused:
        print(f"train: {refused}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from offload_nav.agents.checkpoint import CheckpointError
    resume = not args.no_resume
    try:
        peeked = peek_checkpoint(out) if resume else None
    except CheckpointError as exc:      # a damaged checkpoint: say which, no traceback
        print(f"train: {exc} (--no-resume starts afresh)", file=sys.stderr)
        return 2
    try:
        env = make_training_env(args)
    except ConfigError as exc:      # a bad --ranges / --worlds: say which, no traceback
        print(f"train: {exc}", file=sys.stderr)
        return 2
    from offload_nav.agents.policy_io import PolicyFileError
    from offload_nav.offload.corrections import CorrectionLogError
    try:
        feedback = read_feedback(args, env)
        check_init(args, env)
    except (CorrectionLogError, PolicyFileError) as exc:   # a log or --init file of another state or action
        # set: say which (and where), no traceback
        print(f"train: {exc}", file=sys.stderr)
        env.close()
        return 2
    learning = feedback_record(args, feedback)
    if feedback is not None:
        print(f"train: {learning['feedback_corrections']} corrections read from {len(args.feedback)} log(s), "
              f"{learning['feedback_transitions']} of them with a logged reward and next state (transitions)",
              file=sys.stderr)
    note = resume_note(args, out, peeked)
    if note:
        print(note, file=sys.stderr)
    log = open_episode_log(out, peeked)
    progress = Progress(args.steps, args.quiet)
    writer = tensorboard_writer(out)
    command = " ".join(["rosrun offload_nav train"] + (argv if argv is not None else sys.argv[1:]))
    write_text_atomic(out / "run.json", json.dumps({"command": command, **vars(args), **learning}, indent=2))
    last_plot = [time.monotonic()]

    def on_episode(info):
        log.write(info)
        progress.update(info)
        if writer is not None:
            writer.add_scalar(f"{info.phase}/episode_return", info.episode_return, info.global_step)
        if time.monotonic() - last_plot[0] > 30:
            plot_reward_curve(out / "episodes.csv", out / "reward_curve.png", f"{args.algo} ({args.priority})")
            last_plot[0] = time.monotonic()
        return True

    t0 = time.monotonic()
    # a finished checkpoint needs no env processes: the trainer only checks it and returns its agent
    envs = make_training_envs(args) if args.envs > 1 and not (peeked or {}).get("finished") else None
    try:
        agent = run_trainer(args, env, out, on_episode, resume, envs, feedback)
    except (CheckpointError, PolicyFileError) as exc:   # another run's checkpoint in --out, an --init file
        print(f"train: {exc}", file=sys.stderr)         # that does not fit: say so, no traceback
        if writer is not None:
            writer.close()
        env.close()
        return 2
    finally:
        if envs is not None:
            envs.close()
    progress.close()
    minutes = (time.monotonic() - t0) / 60.0
    outcome, stem = agent.outcome, policy_stem(args, agent)
    done = outcome.already_finished and (out / f"{stem}.pt").exists() and (out / f"{stem}.ts").exists()
    if not done:    # a finished run's files are rewritten only when missing (killed before they were written)
        save_results(args, agent, env, out, minutes, command, learning)
    if writer is not None:
        writer.close()
    env.close()
    files = f"policy {out / (stem + '.pt')}, TorchScript {out / (stem + '.ts')}, curve {out / 'reward_curve.png'}"
    if outcome.already_finished:
        print(f"train: {out / 'checkpoint.pt'} holds this run, finished ({outcome.total_steps} steps): nothing "
              f"to do (--no-resume trains afresh); {files}")
    elif outcome.resumed_from is not None:
        print(f"train: {args.algo} resumed at step {outcome.resumed_from}: steps {outcome.resumed_from}-"
              f"{outcome.global_step} in {minutes:.1f} min ({outcome.updates} updates in all); {files}")
    else:
        print(f"train: {args.algo} {outcome.global_step} steps in {minutes:.1f} min ({outcome.updates} updates); "
              f"{files}")
    if outcome.updates == 0:
        print(untrained_note(args, agent, stem), file=sys.stderr)
        if not args.allow_untrained:
            print(f"train: written as {stem}.pt, not policy.pt: pass --allow-untrained to accept an untrained "
                  "policy", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
