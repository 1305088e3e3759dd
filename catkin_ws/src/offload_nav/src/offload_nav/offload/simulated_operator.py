"""A scripted operator in the fast env, to measure learning from corrections (``bench/feedback.py``).

:class:`EdgeOperator` is the rule a roboticist watching the link would apply: **never query the cloud
outside the network's range or in its outer band** (``s6_network_edge < min_edge``, 0.1: outside the
range or within its last 10 %), where eq. 2.4's capacity is about zero and a query costs its
computation and link time and yields nothing; everywhere else it lets the policy decide. The shipped
Double DQN was trained on worlds that stay within range; in the held-out ``out_of_range`` world it
keeps querying after the link is gone (26 of 30 queries of one episode with s6 < 0), which is what this
operator corrects.

:class:`OperatorInTheLoop` wraps an env: the policy's action goes through the same
:class:`offload_nav.offload.operator.OperatorOverride` the offload agent node uses (the operator's
command holds for one decision) and the same :class:`offload_nav.offload.operator.CorrectionRecorder`
writes the corrections log the node writes, with the step's reward, collisions and next state as the
outcome. So ``train --feedback`` learns from the simulated operator's log exactly as from a real one's.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import gymnasium as gym

from offload_nav.core.params import param, validate
from offload_nav.core.policy import Policy
from offload_nav.offload.corrections import CorrectionLog
from offload_nav.offload.mdp import STATE_NAMES
from offload_nav.offload.operator import CorrectionRecorder, OperatorCommand, OperatorOverride, action_index

_S6 = STATE_NAMES.index("s6_network_edge")


@dataclass
class EdgeOperatorConfig:
    """The scripted operator's rule (module docstring)."""
    min_edge: float = param(0.1, "Robot computation whenever s6_network_edge (distance to the network edge / "
                            "range) is below this: outside the range (negative) or in its outer band",
                            lo=-1.0, hi=1.0)

    def __post_init__(self):
        validate(self, "EdgeOperatorConfig")


class EdgeOperator:
    """The operator's action where it disagrees with the policy's, else None (module docstring)."""

    def __init__(self, config: EdgeOperatorConfig = EdgeOperatorConfig()):
        self.config = config

    def correct(self, state, policy_choice: int, actions) -> Optional[str]:
        """"robot" when the policy would query the cloud where the rule forbids it; None: no correction."""
        offloading = actions.plan(policy_choice).offloading
        if offloading and float(state[_S6]) < self.config.min_edge:
            return "robot"
        return None

    def reason(self, state) -> str:
        return f"no cloud query at the network edge (edge {float(state[_S6]):.2f} < {self.config.min_edge:g})"


class OperatorInTheLoop(gym.Wrapper):
    """``env`` with an operator correcting ``policy``'s actions (module docstring).

    ``step(action)``: ``action`` is the policy's; the env takes the operator's when it corrects it.
    :attr:`corrections` / :attr:`decisions` count this episode's; ``log`` (a CorrectionLog or None)
    receives the corrections and their outcomes."""

    def __init__(self, env, operator: EdgeOperator, policy: Policy, log: Optional[CorrectionLog] = None,
                 episode_tag: str = ""):
        super().__init__(env)
        self.operator, self.policy, self.episode_tag = operator, policy, episode_tag
        self.override = OperatorOverride()
        self.recorder = CorrectionRecorder(log, world="", source="simulated", state_names=STATE_NAMES)
        self.actions = env.unwrapped.actions
        self._obs = None
        self._t = 0.0
        self._episode = ""
        self.corrections = self.decisions = 0

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._obs, self._t = obs, float(info.get("t", 0.0))
        self.recorder.world = str(info.get("world", ""))
        self._episode = f"{self.episode_tag}{self.recorder.world}/seed {kwargs.get('seed')}"
        self.override = OperatorOverride()
        self.corrections = self.decisions = 0
        return obs, info

    def step(self, action):
        state, now = self._obs, self._t
        correction = self.operator.correct(state, action, self.actions)
        if correction is not None:
            # the command holds for this one decision, as a watching operator's click would
            period = float(self.env.unwrapped.config.decision_period)
            self.override.command(OperatorCommand(correction, period, self.operator.reason(state)), now)
        choice, prefix = self.override.apply(action, self.actions, now)
        if prefix is not None:     # the override holds (this decision only): a correction if it disagrees
            scores, _ = self.policy.explain(state)
            if self.recorder.decision(state, self.policy.name, action_index(action, self.actions), scores,
                                      action_index(choice, self.actions), self.actions.names(), now, prefix,
                                      self._episode):
                self.corrections += 1
        self.decisions += 1
        obs, reward, terminated, truncated, info = self.env.step(choice)
        collided = int((info.get("reward_terms") or {}).get("collision", 0.0) != 0.0)
        self.recorder.outcome(reward, collided, obs, terminated or truncated)
        self._obs, self._t = obs, float(info.get("t", now))
        # the episode summary says how often the operator corrected
        if "episode" in info:
            info["episode"] = {**info["episode"], "operator_corrections": self.corrections,
                               "decisions": self.decisions}
        return obs, reward, terminated, truncated, info
