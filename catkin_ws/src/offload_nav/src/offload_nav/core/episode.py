"""The one episode runner: a policy through one episode of any gymnasium env of the package.

Used by ``evaluate`` (fast env and ``--ros``), the agents' :func:`offload_nav.agents.evaluate_policy`,
the parity bench and the graph tests, so every figure comes from the same loop.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

from offload_nav.core.policy import Policy


@dataclass
class EpisodeResult:
    """What one episode gives back."""
    summary: dict                   # the env's ``info["episode"]`` at the end ({} if it gives none)
    episode_return: float           # undiscounted sum of rewards
    steps: int
    terminated: bool
    trajectory: list = field(default_factory=list)   # the env's ``trajectory`` if it keeps one


def run_episode(env, policy: Policy, seed: Optional[int] = None, options: Optional[dict] = None,
                on_step: Optional[Callable[[object, dict], None]] = None) -> EpisodeResult:
    """Resets ``policy`` and ``env`` (with ``seed`` and ``options``), then steps the env with
    ``policy.act(observation, info)`` until it terminates or truncates; ``on_step(env, info)`` is
    called after every step (fault tests kill nodes from it)."""
    policy.reset()
    obs, info = env.reset(seed=seed, options=options)
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs, info))
        total += float(reward)
        steps += 1
        if on_step is not None:
            on_step(env, info)
        if terminated or truncated:
            return EpisodeResult(dict(info.get("episode", {})), total, steps, bool(terminated),
                                 list(getattr(env, "trajectory", [])))
