"""Policies for any env, on the package's one interface (:class:`offload_nav.core.policy.Policy`,
``act(observation, info=None) -> action``): a constant action (always map on the robot =
``ConstantPolicy(0)``, always offload = ``ConstantPolicy(1)``) and a seeded random one.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from offload_nav.core.episode import run_episode
from offload_nav.core.policy import Policy


class ConstantPolicy(Policy):
    """Always the same action."""

    def __init__(self, action: int):
        self.action = int(action)

    def act(self, observation: Any, info: Any = None) -> int:
        return self.action


class RandomPolicy(Policy):
    """Uniformly random actions from its own seeded generator."""

    def __init__(self, n_actions: int, seed: int | None = 0):
        self.n_actions = int(n_actions)
        self.rng = np.random.default_rng(seed)

    def act(self, observation: Any, info: Any = None) -> int:
        return int(self.rng.integers(self.n_actions))


def evaluate_policy(env, policy: Policy, episodes: int, seed: int = 0) -> np.ndarray:
    """Undiscounted returns of ``episodes`` episodes of ``policy`` (episode i reset with seed + i)."""
    return np.array([run_episode(env, policy, seed + i).episode_return for i in range(episodes)])
