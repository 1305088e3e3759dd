"""The one policy interface of the package: ``act(observation, info=None) -> action``.

Everything that decides is a :class:`Policy`: the baselines and the heuristic
(:mod:`offload_nav.offload.baselines`), the trained agents while they learn (DQNAgent, PPOAgent), a loaded
policy file (:class:`offload_nav.agents.policy_io.TorchPolicy`). The env's ``info`` is passed to every
policy; only privileged baselines (the oracles) read it. Actions are ints in ``range(n_actions)``
(the scan ranges of :class:`offload_nav.offload.actions.ActionSet`, the thesis' two by default), or an
:class:`offload_nav.offload.actions.ScanRange` from a privileged baseline that picks any range; a
trained policy's ``act`` is greedy (deterministic).
"""
from __future__ import annotations

from typing import Any, Optional


class Policy:
    """Base class of every policy (see the module docstring)."""
    name = "policy"
    ranges: Optional[tuple] = None
    """The scan ranges (m) its int actions index, as trained (None: the thesis' two, robot and cloud)."""
    map_source = "slam"
    """The env's ``map_source`` it runs in: ``slam`` for every offloading policy; ``true`` for the
    ``true-map`` reference, which plans on the world's exact grid (offload_nav.offload.env.EnvConfig)."""

    def act(self, observation: Any, info: Optional[dict] = None) -> int:
        """The action to take in ``observation`` (a 1-D float vector); ``info``: the env's."""
        raise NotImplementedError

    def reset(self) -> None:
        """Called at the start of each episode."""

    def explain(self, observation: Any, info: Optional[dict] = None) -> tuple[list[float], str]:
        """Scores per action (Q-values or probabilities; empty for rule-based ones) and a reason."""
        return [], self.name
