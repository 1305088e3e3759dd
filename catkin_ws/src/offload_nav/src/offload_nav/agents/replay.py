"""The DQN replay buffer: a ring of numpy arrays, sampled uniformly with replacement.

It stores ``terminated`` (not ``terminated or truncated``) as the done flag, so a transition cut by
a time limit still bootstraps from its next state. Its state (only the filled part) is a dict of
numpy arrays plus the write position, for checkpoints; :meth:`save` / :meth:`load` write it as an
``.npz`` on its own, atomically.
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
