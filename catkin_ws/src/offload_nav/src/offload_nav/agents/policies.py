"""The one policy interface, ``act(observation) -> action``, and the simple policies.

Anything with that method is a :class:`Policy`: a trained agent (DQNAgent, PPOAgent), a loaded
policy file (:class:`~offload_nav.agents.policy_io.TorchPolicy`), a heuristic, or the baselines
below (always map on the robot = ``ConstantPolicy(0)``, always offload = ``ConstantPolicy(1)``).
Actions are ints in ``range(n_actions)``; a trained policy's ``act`` is greedy (deterministic).
The agents and the policies here also take an optional, ignored ``info``
(``act(observation, info=None)``), so they fit the :mod:`offload_nav.policies` interface, whose
privileged baselines read the env's info.
"""
from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Policy(Protocol):
    def act(self, observation: Any) -> int:
        """The action to take in ``observation`` (a 1-D float vector)."""
        ...


class ConstantPolicy:
    """Always the same action."""

    def __init__(self, action: int):
        self.action = int(action)

    def act(self, observation: Any, info: Any = None) -> int:
        return self.action


class RandomPolicy:
    """Uniformly random actions from its own seeded generator."""

    def __init__(self, n_actions: int, seed: int | None = 0):
        self.n_actions = int(n_actions)
        self.rng = np.random.default_rng(seed)

    def act(self, observation: Any, info: Any = None) -> int:
        return int(self.rng.integers(self.n_actions))


def evaluate_policy(env, policy: Policy, episodes: int, seed: int = 0) -> np.ndarray:
    """Undiscounted returns of ``episodes`` episodes of ``policy`` (episode i reset with seed + i)."""
    returns = np.zeros(episodes)
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy.act(obs))
            returns[i] += float(reward)
            done = terminated or truncated
    return returns
