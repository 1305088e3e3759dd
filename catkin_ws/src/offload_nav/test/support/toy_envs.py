"""Tiny gymnasium envs whose optimal policies are known, for testing the agents (as SB3's
``IdentityEnv``): a contextual bandit and a two-action chain with a computable Q*.

Both have a 1-D Box observation (a one-hot of the state, optionally followed by noise features) and
a Discrete action space, like the offloading env, and draw all randomness from ``self.np_random``,
so ``reset(seed=...)`` fixes an episode.
"""
from __future__ import annotations

from typing import Optional, Sequence

import gymnasium as gym
import numpy as np


class ContextBanditEnv(gym.Env):
    """One-step episodes: a random context c is shown (one-hot), action a earns ``payoff[c][a]``
    (plus Gaussian noise of std ``reward_noise``) and the episode terminates. Q*(c, a) = payoff[c][a]."""

    metadata = {"render_modes": []}

    def __init__(self, payoff: Sequence[Sequence[float]] = ((1.0, 0.0), (0.0, 1.0), (0.2, 0.6)),
                 reward_noise: float = 0.0, noise_features: int = 0):
        self.payoff = np.asarray(payoff, np.float64)
        self.n_contexts, n_actions = self.payoff.shape
        self.reward_noise = float(reward_noise)
        self.noise_features = int(noise_features)
        size = self.n_contexts + self.noise_features
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (size,), np.float32)
        self.action_space = gym.spaces.Discrete(n_actions)
        self.observation_names = [f"context_{i}" for i in range(self.n_contexts)] + \
                                 [f"noise_{i}" for i in range(self.noise_features)]
        self.context = 0

    def _obs(self) -> np.ndarray:
        obs = np.zeros(self.observation_space.shape, np.float32)
        obs[self.context] = 1.0
        if self.noise_features:
            obs[self.n_contexts:] = self.np_random.uniform(-1.0, 1.0, self.noise_features)
        return obs

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        self.context = int(self.np_random.integers(self.n_contexts))
        return self._obs(), {"context": self.context}

    def step(self, action):
        reward = float(self.payoff[self.context, int(action)])
        if self.reward_noise:
            reward += float(self.np_random.normal(0.0, self.reward_noise))
        return self._obs(), reward, True, False, {"context": self.context}

    def optimal_q(self) -> np.ndarray:
        """Q*(context, action)."""
        return self.payoff.copy()


class ChainEnv(gym.Env):
    """States 0 .. n-1 in a row, an episode starting in a random one. Action 1 moves right: from
    the last state it reaches the goal (reward ``goal_reward``, terminated). Action 0 cashes out with
    ``quit_rewards[s]`` and terminates. Episodes are truncated after ``max_steps``. The optimal choice
    depends on the state and on gamma (delayed versus immediate reward); :meth:`optimal_q` gives Q*."""

    metadata = {"render_modes": []}

    def __init__(self, quit_rewards: Sequence[float] = (0.9, 0.5, 1.0, 0.3), goal_reward: float = 1.0,
                 max_steps: int = 20, reward_noise: float = 0.0):
        self.quit_rewards = np.asarray(quit_rewards, np.float64)
        self.n_states = len(self.quit_rewards)
        self.goal_reward = float(goal_reward)
        self.max_steps = int(max_steps)
        self.reward_noise = float(reward_noise)
        self.observation_space = gym.spaces.Box(0.0, 1.0, (self.n_states,), np.float32)
        self.action_space = gym.spaces.Discrete(2)
        self.observation_names = [f"at_{i}" for i in range(self.n_states)]
        self.state = 0
        self.steps = 0

    def _obs(self) -> np.ndarray:
        obs = np.zeros(self.n_states, np.float32)
        obs[self.state] = 1.0
        return obs

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        self.state = int(self.np_random.integers(self.n_states))
        self.steps = 0
        return self._obs(), {}

    def step(self, action):
        self.steps += 1
        if int(action) == 0:
            reward, terminated = float(self.quit_rewards[self.state]), True
        elif self.state == self.n_states - 1:
            reward, terminated = self.goal_reward, True
        else:
            self.state += 1
            reward, terminated = 0.0, False
        if self.reward_noise:
            reward += float(self.np_random.normal(0.0, self.reward_noise))
        truncated = not terminated and self.steps >= self.max_steps
        return self._obs(), reward, terminated, truncated, {"state": self.state}

    def optimal_q(self, gamma: float) -> np.ndarray:
        """Q*(state, action) by value iteration (the time limit never binds: n_states < max_steps)."""
        q = np.zeros((self.n_states, 2))
        for _ in range(10 * self.n_states):
            v = q.max(axis=1)
            q[:, 0] = self.quit_rewards
            q[:-1, 1] = gamma * v[1:]
            q[-1, 1] = self.goal_reward
        return q


class Tagged(gym.Wrapper):
    """An env whose infos carry ``tag`` (which env of a vector env an episode came from)."""

    def __init__(self, env: gym.Env, tag: int):
        super().__init__(env)
        self.tag = tag

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, {**info, "tag": self.tag}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {**info, "tag": self.tag}


def tagged(env_class: type, tag: int, **kwargs) -> gym.Env:
    """``env_class(**kwargs)`` tagged ``tag``: a picklable env factory (with functools.partial)."""
    return Tagged(env_class(**kwargs), tag)
