"""The buffers: DQN's replay buffer, a ring of numpy arrays sampled uniformly with replacement, and
PPO's rollout buffer, the steps of the current policy and their GAE advantages.

The replay buffer stores ``terminated`` (not ``terminated or truncated``) as the done flag, so a
transition cut by a time limit still bootstraps from its next state. A buffer's state (only the filled
part) is a dict of numpy arrays plus the write position, for checkpoints; :meth:`ReplayBuffer.save` /
:meth:`ReplayBuffer.load` write the replay buffer as an ``.npz`` on its own, atomically.
"""
from __future__ import annotations

import os
from typing import NamedTuple

import numpy as np
import torch

from offload_nav.core.file_io import atomic_write

FIELDS = ("obs", "actions", "rewards", "next_obs", "dones")


class Batch(NamedTuple):
    """A sampled mini-batch as torch tensors: obs (B, n) float32, actions (B,) int64, rewards (B,)
    float32, next_obs (B, n) float32, dones (B,) float32 (1 = terminal, no bootstrap)."""
    obs: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    next_obs: torch.Tensor
    dones: torch.Tensor


class ReplayBuffer:
    def __init__(self, capacity: int, obs_size: int):
        if capacity < 1 or obs_size < 1:
            raise ValueError(f"ReplayBuffer needs capacity >= 1 and obs_size >= 1, got {capacity}, {obs_size}")
        self.capacity, self.obs_size = int(capacity), int(obs_size)
        self.obs = np.zeros((capacity, obs_size), np.float32)
        self.next_obs = np.zeros((capacity, obs_size), np.float32)
        self.actions = np.zeros(capacity, np.int64)
        self.rewards = np.zeros(capacity, np.float32)
        self.dones = np.zeros(capacity, np.float32)
        self.pos = 0       # next slot to write
        self.size = 0      # filled slots

    def __len__(self) -> int:
        return self.size

    def add(self, obs, action: int, reward: float, next_obs, terminated: bool) -> None:
        i = self.pos
        self.obs[i] = obs
        self.next_obs[i] = next_obs
        self.actions[i] = action
        self.rewards[i] = reward
        self.dones[i] = float(terminated)
        self.pos = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = rng.integers(0, self.size, size=batch_size)
        return Batch(torch.from_numpy(self.obs[idx]), torch.from_numpy(self.actions[idx]),
                     torch.from_numpy(self.rewards[idx]), torch.from_numpy(self.next_obs[idx]),
                     torch.from_numpy(self.dones[idx]))

    # --- state ----------------------------------------------------------------------------
    def state_dict(self) -> dict[str, np.ndarray]:
        """The filled part of the buffer and its write position, as numpy arrays."""
        n = self.size
        state = {name: getattr(self, name)[:n].copy() for name in FIELDS}
        state["meta"] = np.array([self.capacity, self.obs_size, self.pos, self.size], np.int64)
        return state

    def load_state_dict(self, state: dict) -> None:
        """Restores :meth:`state_dict` output (numpy arrays or tensors); ValueError when it does not fit."""
        arrays = {k: np.asarray(v.numpy() if isinstance(v, torch.Tensor) else v) for k, v in state.items()}
        missing = [k for k in FIELDS + ("meta",) if k not in arrays]
        if missing:
            raise ValueError(f"replay state lacks {missing}")
        capacity, obs_size, pos, size = (int(v) for v in arrays["meta"])
        if capacity != self.capacity or obs_size != self.obs_size:
            raise ValueError(f"replay state is for capacity {capacity} and {obs_size} observation values, "
                             f"this buffer has {self.capacity} and {self.obs_size}")
        if not (0 <= size <= capacity and 0 <= pos < capacity):
            raise ValueError(f"replay state has an invalid position {pos} / size {size}")
        for name in FIELDS:
            a = arrays[name]
            want = (size, obs_size) if name in ("obs", "next_obs") else (size,)
            if a.shape != want:
                raise ValueError(f"replay state '{name}' has shape {a.shape}, expected {want}")
            getattr(self, name)[:size] = a
        self.pos, self.size = pos, size

    def save(self, path: str | os.PathLike) -> None:
        """Writes the buffer to ``path`` as an .npz, atomically (a temp file then os.replace)."""
        state = self.state_dict()
        atomic_write(path, lambda fh: np.savez(fh, **state))

    @classmethod
    def load(cls, path: str | os.PathLike) -> "ReplayBuffer":
        """Reads a buffer written by :meth:`save` (numpy arrays only: ``allow_pickle=False``)."""
        with np.load(os.fspath(path), allow_pickle=False) as data:
            state = {k: data[k] for k in data.files}
        if "meta" not in state:
            raise ValueError(f"{os.fspath(path)}: not a replay buffer file")
        buf = cls(int(state["meta"][0]), int(state["meta"][1]))
        buf.load_state_dict(state)
        return buf


class RolloutBuffer:
    """``n_steps`` steps of ``n_envs`` envs (numpy arrays, step-major: ``obs[t, i]`` is env i at its
    t-th step of the rollout) of the current policy, and their GAE advantages."""

    FIELDS = ("obs", "actions", "logps", "rewards", "values", "dones")

    def __init__(self, n_steps: int, obs_size: int, n_envs: int = 1):
        self.n_steps, self.obs_size, self.n_envs = n_steps, obs_size, n_envs
        self.obs = np.zeros((n_steps, n_envs, obs_size), np.float32)
        self.actions = np.zeros((n_steps, n_envs), np.int64)
        self.logps = np.zeros((n_steps, n_envs), np.float32)
        self.rewards = np.zeros((n_steps, n_envs), np.float32)
        self.values = np.zeros((n_steps, n_envs), np.float32)
        self.dones = np.zeros((n_steps, n_envs), np.float32)   # the episode ended after this step
        self.pos = 0

    @property
    def full(self) -> bool:
        return self.pos >= self.n_steps

    def add(self, obs, action, logp, reward, value, done) -> None:
        """One step of every env: per-env sequences (with one env: scalars and one observation)."""
        i = self.pos
        self.obs[i], self.actions[i], self.logps[i] = obs, action, logp
        self.rewards[i], self.values[i], self.dones[i] = reward, value, np.asarray(done, np.float32)
        self.pos += 1

    def advantages(self, last_value, gamma: float, lam: float) -> tuple[np.ndarray, np.ndarray]:
        """GAE(lambda) advantages and the returns (advantage + value) of the full rollout, flattened
        step-major; ``last_value``: V of each env's observation after the rollout (a float for one env)."""
        next_value = np.broadcast_to(np.asarray(last_value, np.float64), (self.n_envs,))
        adv = np.zeros((self.n_steps, self.n_envs), np.float64)
        gae = np.zeros(self.n_envs, np.float64)
        for t in reversed(range(self.n_steps)):
            if t < self.n_steps - 1:
                next_value = self.values[t + 1].astype(np.float64)
            nonterminal = 1.0 - self.dones[t].astype(np.float64)
            delta = self.rewards[t].astype(np.float64) + gamma * next_value * nonterminal - self.values[t]
            gae = delta + gamma * lam * nonterminal * gae
            adv[t] = gae
        return adv.reshape(-1).astype(np.float32), (adv + self.values).reshape(-1).astype(np.float32)

    def cut(self, t: int, i: int, bootstrap: float) -> None:
        """Ends env i's episode after its step t as a time limit would: no link to what follows, its
        reward plus ``bootstrap`` (gamma * V of the state it was cut in)."""
        self.rewards[t, i] += bootstrap
        self.dones[t, i] = 1.0

    def state_dict(self) -> dict:
        n = self.pos
        state = {name: getattr(self, name)[:n].copy() for name in self.FIELDS}
        state["meta"] = np.array([self.n_steps, self.obs_size, self.pos, self.n_envs], np.int64)
        return state

    @staticmethod
    def shape_of(state: dict) -> tuple[int, int, int, int]:
        """(n_steps, obs_size, pos, n_envs) of a :meth:`state_dict` (older ones: one env)."""
        meta = [int(v) for v in state["meta"]]
        return meta[0], meta[1], meta[2], meta[3] if len(meta) > 3 else 1

    def load_state_dict(self, state: dict) -> None:
        n_steps, obs_size, pos, n_envs = self.shape_of(state)
        if (n_steps, obs_size, n_envs) != (self.n_steps, self.obs_size, self.n_envs) or not 0 <= pos <= n_steps:
            raise ValueError(f"rollout state for n_steps {n_steps}, obs {obs_size}, {n_envs} env(s), pos {pos} "
                             f"does not fit n_steps {self.n_steps}, obs {self.obs_size}, {self.n_envs} env(s)")
        for name in self.FIELDS:
            target = getattr(self, name)
            target[:pos] = np.asarray(state[name]).reshape(target[:pos].shape)
        self.pos = pos
