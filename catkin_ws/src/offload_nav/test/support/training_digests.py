"""Digests of the trainers' numerics: the shipped policies' weights and seeded short training runs.

A digest is the SHA-256 of every tensor of an agent's state (networks and optimizer; names, dtypes,
shapes and bytes) and of every episode the run reported, so one flipped bit of a weight or one
changed episode changes it. ``training_digests.json`` beside this file holds them;
test_training_digests.py recomputes and compares them, and fails when the numerics change.

    python test/support/training_digests.py                 # the short runs' digests, compared with the file
    python test/support/training_digests.py --write         # store them (only for an intended change)
    python test/support/training_digests.py --shipped DIR   # retrain models/*.pt by their recorded commands
                                                            # in DIR (minutes each) and compare their weights

For each shipped policy the file keeps the digest of its weights (``weights``) and of the weights its
recorded command gives with this code (``retrained``); the two differ when the env or the trainers
changed after the policy was trained.
"""
from __future__ import annotations

import argparse
import csv
import functools
import hashlib
import json
import os
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

HERE = Path(__file__).resolve().parent
PKG = HERE.parents[1]
DIGESTS = HERE / "training_digests.json"
SHIPPED = ("offload_ddqn.pt", "offload_dqn.pt", "offload_ppo.pt", "offload_ddqn_3range.pt")


# --- digests ----------------------------------------------------------------------------------
def _leaves(x: Any, name: str = ""):
    if isinstance(x, dict):
        for k in sorted(x, key=str):
            yield from _leaves(x[k], f"{name}/{k}")
    elif isinstance(x, (list, tuple)):
        for i, v in enumerate(x):
            yield from _leaves(v, f"{name}/{i}")
    else:
        yield name, x


def _plain(x: Any) -> Any:
    """numpy scalars and arrays as Python values, for JSON."""
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    return x


def state_digest(state: Any) -> str:
    """Every tensor (and plain number) of a nested state dict: its name, dtype, shape and bytes."""
    h = hashlib.sha256()
    for name, leaf in _leaves(state):
        h.update(name.encode())
        if isinstance(leaf, torch.Tensor):
            t = leaf.detach().cpu().contiguous()
            h.update(f"{t.dtype}{tuple(t.shape)}".encode())
            h.update(t.numpy().tobytes())
        else:
            h.update(repr(leaf).encode())
    return h.hexdigest()


def rows_digest(rows: list[dict]) -> str:
    return hashlib.sha256(json.dumps(_plain(rows), sort_keys=True).encode()).hexdigest()


def episode_rows(infos) -> list[dict]:
    """The callback's EpisodeInfos as rows: every scalar field and stat, and the env's info."""
    return [{**i.as_row(), "info": i.info} for i in infos]


def policy_file_digest(path: str | os.PathLike) -> str:
    """The digest of a policy file's weights (its state dict; the metadata, timings included, left out)."""
    return state_digest(torch.load(path, map_location="cpu", weights_only=True)["state_dict"])


# --- the seeded short runs ----------------------------------------------------------------------
def _toys():
    sys.path.insert(0, str(HERE.parent))       # test/, when this file runs as a script
    from support import toy_envs
    return toy_envs


def _vector(env_class, n=2, **kwargs):
    from offload_nav.core.vector_env import make_vector_env
    return make_vector_env([functools.partial(_toys().tagged, env_class, i, **kwargs) for i in range(n)],
                           asynchronous=False)


def _one_hot(i: int, n: int = 3) -> np.ndarray:
    x = np.zeros(n, np.float32)
    x[i] = 1.0
    return x


def _corrections():
    from offload_nav.offload.corrections import Feedback
    # the operator's arm in context 2, once with the outcome logged and once without
    return [Feedback(state=_one_hot(2), operator_action=0, policy_action=1, reward=0.2, collisions=0,
                     next_state=_one_hot(2), done=True, correction={}),
            Feedback(state=_one_hot(0), operator_action=0, policy_action=1, reward=None, collisions=0,
                     next_state=None, done=False, correction={})]


def _train(train, env, steps, config, stop_at=None, **kwargs):
    """One run, straight or (``stop_at``) stopped by the callback at that global step and resumed from its
    checkpoint; returns (the agent's state, the episode rows of the whole run)."""
    infos = []
    if stop_at is None:
        agent = train(env, steps, config, callback=infos.append, **kwargs)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            train(env, steps, config, checkpoint_dir=tmp, callback=lambda i: (infos.append(i), i.global_step < stop_at)[1],
                  **kwargs)
            agent = train(env, steps, config, checkpoint_dir=tmp, callback=infos.append, **kwargs)
    return agent.state_dict(), episode_rows(infos)


def _dqn(double, stop_at=None, envs=1):
    from offload_nav.agents import DQNConfig, RandomPolicy, dqn
    toys = _toys()
    # a high learning rate and a target net a few steps behind: the two targets pick different actions
    config = DQNConfig(double=double, learning_rate=5e-3, learning_starts=50, batch_size=16, train_frequency=2,
                       tau=0.05, target_update_interval=3, hidden=[16, 16], checkpoint_interval=40, seed=3)
    single = toys.ChainEnv(reward_noise=0.1, max_steps=5)
    env = single if envs == 1 else _vector(toys.ChainEnv, envs, reward_noise=0.1, max_steps=5)
    try:
        return _train(dqn.train, env, 400, config, stop_at, warm_start_policy=RandomPolicy(2, seed=7),
                      warm_start_env=single)
    finally:
        env.close()


def _ppo(stop_at=None, envs=1):
    from offload_nav.agents import PPOConfig, ppo
    toys = _toys()
    config = PPOConfig(n_steps=64, batch_size=16, n_epochs=2, actor_hidden=[16, 16], critic_hidden=[16, 16],
                       checkpoint_interval=30, seed=2)
    env = toys.ChainEnv(reward_noise=0.1, max_steps=3) if envs == 1 else \
        _vector(toys.ChainEnv, envs, reward_noise=0.1, max_steps=3)
    try:
        return _train(ppo.train, env, 400, config, stop_at)
    finally:
        env.close()


def _with_feedback(algo, envs=1):
    """A fine-tune of a seeded policy file with corrections (and pre-training) on the bandit."""
    from offload_nav.agents import DQNAgent, DQNConfig, PPOAgent, PPOConfig, dqn, ppo
    from offload_nav.agents.feedback import FeedbackConfig
    from offload_nav.agents.policy_io import save_policy
    toys = _toys()
    payoff = ((1.0, 0.0), (0.0, 1.0), (0.2, 0.6))
    env = toys.ContextBanditEnv(payoff) if envs == 1 else _vector(toys.ContextBanditEnv, envs, payoff=payoff)
    names = [f"context_{i}" for i in range(3)]
    fc = FeedbackConfig(pretrain_steps=20)
    with tempfile.TemporaryDirectory() as tmp:
        init = Path(tmp) / "init.pt"
        try:
            if algo == "dqn":
                config = DQNConfig(learning_starts=40, batch_size=16, hidden=[16, 16], seed=5)
                save_policy(init, DQNAgent(3, 2, DQNConfig(hidden=[16, 16], seed=9)), observation_names=names)
                return _train(dqn.train, env, 300, config, feedback=_corrections(), feedback_config=fc,
                              init_policy=init)
            config = PPOConfig(n_steps=64, batch_size=16, n_epochs=2, actor_hidden=[16, 16], critic_hidden=[16, 16],
                               seed=5)
            save_policy(init, PPOAgent(3, 2, PPOConfig(actor_hidden=[16, 16], critic_hidden=[16, 16], seed=9)),
                        observation_names=names)
            return _train(ppo.train, env, 300, config, feedback=_corrections(), feedback_config=fc,
                          init_policy=init)
        finally:
            env.close()


def _cli(algo, envs=1):
    """`train` on the real env (its yaml configs, the heuristic's warm start): the policy file's weights
    and episodes.csv."""
    from offload_nav.cli.train import main
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        args = ["--algo", algo, "--env", "OffloadNav-OpenRoom-v0", "--steps", "40", "--warm-start", "1",
                "--max-episode-time", "6", "--envs", str(envs), "--out", str(out), "--quiet", "--allow-untrained"]
        if main(args) != 0:
            raise RuntimeError(f"train {' '.join(args)} failed")
        state = torch.load(out / "policy.pt", weights_only=True)["state_dict"]
        with open(out / "episodes.csv", newline="") as fh:
            return state, list(csv.DictReader(fh))


RUNS: dict[str, Callable[[], tuple[Any, list]]] = {
    "ddqn": functools.partial(_dqn, True),
    "dqn": functools.partial(_dqn, False),
    "ddqn_resumed": functools.partial(_dqn, True, stop_at=200),
    "ddqn_2envs": functools.partial(_dqn, True, envs=2),
    "ddqn_2envs_resumed": functools.partial(_dqn, True, stop_at=166, envs=2),   # env 1 mid-episode
    "ddqn_feedback": functools.partial(_with_feedback, "dqn"),
    "ddqn_feedback_2envs": functools.partial(_with_feedback, "dqn", envs=2),
    "ppo": _ppo,
    "ppo_resumed": functools.partial(_ppo, stop_at=230),
    "ppo_2envs": functools.partial(_ppo, envs=2),
    "ppo_2envs_resumed": functools.partial(_ppo, stop_at=230, envs=2),
    "ppo_feedback": functools.partial(_with_feedback, "ppo"),
    "ppo_feedback_2envs": functools.partial(_with_feedback, "ppo", envs=2),
    "cli_ddqn_open_room": functools.partial(_cli, "ddqn"),
}
"""The short runs: each algorithm on the toy chain (its time limits make PPO bootstrap), straight and
stopped then resumed, one env and two stepped together, fine-tuned with corrections on the bandit,
and the command line on the real env."""

RESUMES_EXACTLY = {"ddqn_resumed": "ddqn", "ppo_resumed": "ppo"}
"""One env resumes exactly: these runs' digests are the straight runs' (not stored apart)."""


def expected(stored: dict, name: str) -> dict:
    return stored["runs"][RESUMES_EXACTLY.get(name, name)]


def run_digests(name: str) -> dict[str, str]:
    state, rows = RUNS[name]()
    return {"state": state_digest(state), "episodes": rows_digest(rows), "n_episodes": len(rows)}


def load() -> dict:
    with open(DIGESTS) as fh:
        return json.load(fh)


# --- the shipped policies, retrained -------------------------------------------------------------
def shipped_command(model: str) -> list[str]:
    """The `train` arguments a shipped policy's metadata records, without its --out."""
    command = torch.load(PKG / "models" / model, weights_only=True)["metadata"]["extra"]["command"]
    words = shlex.split(command)[3:]   # after "rosrun offload_nav train"
    if "--out" in words:
        i = words.index("--out")
        del words[i:i + 2]
    return words


def retrain_shipped(model: str, out_dir: Path) -> str:
    """Runs the model's recorded command (niced) into ``out_dir``/<model> and returns its weights' digest."""
    out = out_dir / Path(model).stem
    cmd = ["nice", "-n", "10", sys.executable, str(PKG / "scripts" / "train"), *shipped_command(model),
           "--out", str(out)]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)
    return policy_file_digest(out / "policy.pt")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--write", action="store_true", help="store the digests computed (an intended change)")
    p.add_argument("--shipped", metavar="DIR", help="retrain the shipped policies into DIR and compare")
    p.add_argument("--only", nargs="+", help="these runs or models only")
    args = p.parse_args(argv)
    stored = load() if DIGESTS.exists() else {}
    failed = []
    if args.shipped:
        for model in args.only or SHIPPED:
            got = retrain_shipped(model, Path(args.shipped))
            entry = stored.setdefault("shipped", {}).setdefault(model, {})
            shipped = policy_file_digest(PKG / "models" / model)
            print(f"{model}: retrained {got} ({'=' if got == shipped else '!='} models/{model}), "
                  f"{'as stored' if got == entry.get('retrained') else 'differs from the stored'}", flush=True)
            failed += [] if got == entry.get("retrained") else [model]
            if args.write:
                entry.update(weights=shipped, retrained=got, command=shipped_command(model))
        if args.write:
            DIGESTS.write_text(json.dumps(stored, indent=2, sort_keys=True) + "\n")
        return 1 if failed else 0
    runs = {}
    for name in args.only or RUNS:
        runs[name] = run_digests(name)
        same = name in RESUMES_EXACTLY.keys() | stored.get("runs", {}).keys() and expected(stored, name) == runs[name]
        print(f"{name}: {runs[name]} {'(as stored)' if same else '(differs from the stored digests)'}", flush=True)
        failed += [] if same else [name]
    if args.write:
        stored.setdefault("runs", {}).update({k: v for k, v in runs.items() if k not in RESUMES_EXACTLY})
        stored["torch"] = torch.__version__
        DIGESTS.write_text(json.dumps(stored, indent=2, sort_keys=True) + "\n")
        print(f"wrote {DIGESTS}")
        return 0
    return 1 if failed else 0


if __name__ == "__main__":
    if str(PKG / "src") not in sys.path:
        try:
            import offload_nav  # noqa: F401
        except ImportError:
            sys.path.insert(0, str(PKG / "src"))
    raise SystemExit(main())
