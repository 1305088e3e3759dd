"""What the trainers share besides a run's scaffolding (:mod:`.training`): the per-episode callback
record, space and observation checks, deterministic torch.

The training callback
---------------------
``train(..., callback=fn)`` calls ``fn(info)`` once at the end of every complete episode, with an
:class:`EpisodeInfo`. The warm-start episodes of DQN are reported too (``phase == "warm_start"``),
then the learning episodes (``phase == "train"``). ``fn`` returning ``False`` (not just a falsy
``None``) stops training at that episode boundary (with several envs, once every episode ending at
that step has been reported); a checkpoint is written first when the trainer
has a ``checkpoint_dir``, so such a stop resumes exactly. An episode still running when
``total_steps`` is reached is not reported. With several envs (a vector env) every finished
episode of every env is reported, in env order within a step. A command line drives a progress bar from
``global_step / total_steps`` and writes ``info.as_row()`` to a CSV.
"""
from __future__ import annotations

import contextlib
import dataclasses
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Optional

import numpy as np
import torch

from offload_nav.core.params import ConfigError
from offload_nav.core.vector_env import EnvBatch

PHASES = ("warm_start", "train")


@dataclass
class EpisodeInfo:
    """One finished episode, as the training callback receives it."""
    phase: str
    """"warm_start" (DQN's heuristic episodes filling the buffer) or "train"."""
    episode: int
    """0-based index of the episode within its phase; continues across a resume."""
    episode_return: float
    """Undiscounted sum of the episode's rewards."""
    length: int
    """Steps in the episode."""
    global_step: int
    """Steps the learning agent has taken so far, this episode included (0 during warm start)."""
    total_steps: int
    """The run's ``total_steps``."""
    terminated: bool
    """The episode reached a terminal state (as opposed to being truncated by a time limit)."""
    truncated: bool
    epsilon: Optional[float] = None
    """DQN: the exploration rate at the episode's last step; None for PPO and warm start."""
    loss: Optional[float] = None
    """Mean training loss of the gradient steps taken during the episode; None when there were none."""
    stats: dict = field(default_factory=dict)
    """Algorithm-specific numbers: DQN ``q_mean`` (mean Q of the taken actions in the trained
    batches); PPO the latest update's ``policy_loss``, ``value_loss``, ``entropy``, ``approx_kl``,
    ``clip_fraction``; ``updates`` so far."""
    info: dict = field(default_factory=dict)
    """The env's ``info`` dict of the episode's last step."""
    env: int = 0
    """Index of the env the episode ran in (a vector env's; 0 with one env)."""

    def as_row(self) -> dict[str, Any]:
        """The scalar fields and stats as one flat dict (a CSV row); ``info`` is left out."""
        row = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in ("stats", "info")}
        row.update({k: v for k, v in self.stats.items() if isinstance(v, (int, float, bool, str)) or v is None})
        return row


Callback = Callable[[EpisodeInfo], Optional[bool]]


def space_sizes(env) -> tuple[int, int]:
    """(observation size, number of actions) of an env (or an EnvBatch: its envs' spaces) with a 1-D
    Box observation and a Discrete action space starting at 0; TypeError for any other env."""
    import gymnasium as gym
    obs_space, act_space = env.observation_space, env.action_space
    if not isinstance(obs_space, gym.spaces.Box) or len(obs_space.shape) != 1 or obs_space.shape[0] < 1:
        raise TypeError(f"the agents need a 1-D Box observation space, got {obs_space}")
    if not isinstance(act_space, gym.spaces.Discrete) or int(act_space.start) != 0 or int(act_space.n) < 2:
        raise TypeError(f"the agents need a Discrete(n >= 2) action space starting at 0, got {act_space}")
    return int(obs_space.shape[0]), int(act_space.n)


def observation_names_of(env, obs_size: int) -> Optional[list[str]]:
    """The env's ``observation_names`` (on it or its unwrapped env; a vector env's from its first env)
    when it has one name per value."""
    envs = EnvBatch(env)
    if envs.is_vector:
        return _names(envs.observation_names(), obs_size)
    for e in (env, getattr(env, "unwrapped", env)):
        names = getattr(e, "observation_names", None)
        if names is not None:
            return _names(names, obs_size)
    return None


def _names(names, obs_size: int) -> Optional[list[str]]:
    if names is None:
        return None
    names = [str(n) for n in names]
    return names if len(names) == obs_size else None


def check_observation(obs: Any, obs_size: int, where: str) -> np.ndarray:
    """The observation as a float32 vector; ValueError when it has the wrong size or is not finite."""
    x = np.asarray(obs, dtype=np.float32).reshape(-1)
    if x.shape[0] != obs_size:
        raise ValueError(f"{where}: observation has {x.shape[0]} values, expected {obs_size}")
    if not np.isfinite(x).all():
        raise ValueError(f"{where}: observation is not finite: {x.tolist()}")
    return x


def check_hidden(value: Any, name: str, source: str) -> None:
    """A list of hidden layer widths: non-empty, positive integers."""
    if (not isinstance(value, (list, tuple)) or not value
            or any(isinstance(h, bool) or not isinstance(h, int) or not 1 <= h <= 4096 for h in value)):
        raise ConfigError(f"{source}: parameter '{name}' = {value!r}: expected a non-empty list of layer "
                          "widths, integers in [1, 4096]")


def episode_seed(rng: np.random.Generator) -> int:
    """The seed of the next ``env.reset``: every episode is reseeded from the trainer's generator, so
    a run resumed from a checkpoint (written between episodes) sees the same episodes."""
    return int(rng.integers(0, 2**31 - 1))


def callback_says_stop(callback: Optional[Callback], info: EpisodeInfo) -> bool:
    return callback is not None and callback(info) is False


def mean_or_none(values: list[float]) -> Optional[float]:
    return float(np.mean(values)) if values else None


@contextlib.contextmanager
def deterministic_torch(threads: int = 1) -> Iterator[None]:
    """Single-threaded, deterministic torch for the duration of a training run (restored after):
    the same seed then gives bit-identical weights on the same machine."""
    prev_threads = torch.get_num_threads()
    prev_det = torch.are_deterministic_algorithms_enabled()
    prev_warn = torch.is_deterministic_algorithms_warn_only_enabled()
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)
    try:
        yield
    finally:
        torch.use_deterministic_algorithms(prev_det, warn_only=prev_warn)
        torch.set_num_threads(prev_threads)


@contextlib.contextmanager
def seeded_init(seed: int) -> Iterator[None]:
    """A context in which torch's global generator is seeded with ``seed``, restored afterwards, so
    building networks neither depends on nor disturbs the caller's torch RNG."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        yield
