"""The offloading baselines, on the package's one interface (:class:`offload_nav.core.policy.Policy`).

Baselines of the thesis (section 3.4.7) and its heuristic (section 3.4.6):

* ``all-robot``: always 0 (map on board with the 1.2 m scan).
* ``all-cloud``: always 1.
* ``oracle``: knows the true range to the nearest obstacle ahead (``info["true_front_range"]``, from
  the full 12 m sensor reading) and scans just beyond it: the robot scan when the obstacle is within
  the robot's range, otherwise the cloud.
* ``heuristic``: offload at the start, then whenever the cloud staleness passes a threshold, and
  never when close to the network edge.

Learned policies (DQN, Double DQN, PPO) are loaded from a policy file by :func:`make_policy`.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Optional

import numpy as np

from offload_nav.core.params import param, validate
from offload_nav.core.paths import resolve
from offload_nav.core.policy import Policy
from offload_nav.offload.mdp import CLOUD, ROBOT, STATE_NAMES

_S6 = STATE_NAMES.index("s6_network_edge")
_STALE = STATE_NAMES.index("cloud_staleness")

BASELINES = ("all-robot", "all-cloud", "oracle", "heuristic")


class AllRobot(Policy):
    name = "all-robot"

    def act(self, observation, info=None):
        return ROBOT

    def explain(self, observation, info=None):
        return [], "always robot"


class AllCloud(Policy):
    name = "all-cloud"

    def act(self, observation, info=None):
        return CLOUD

    def explain(self, observation, info=None):
        return [], "always cloud"


class Oracle(Policy):
    name = "oracle"

    def __init__(self, robot_range: float = 1.2, margin: float = 0.1):
        self.robot_range = robot_range
        self.margin = margin

    def act(self, observation, info=None):
        if info is None or "true_front_range" not in info:
            raise ValueError("the oracle policy needs info['true_front_range'] (the true range ahead)")
        r = float(info["true_front_range"])
        return ROBOT if r + self.margin <= self.robot_range else CLOUD

    def explain(self, observation, info=None):
        r = float((info or {}).get("true_front_range", math.nan))
        a = self.act(observation, info) if info and "true_front_range" in info else ROBOT
        return [], f"obstacle ahead at {r:.2f} m: {'within' if a == ROBOT else 'beyond'} the robot's range"


@dataclass
class HeuristicConfig:
    """The thesis' heuristic policy (section 3.4.6), used to warm-start the replay buffer too."""
    staleness_threshold: float = param(0.33, "Offload when cloud_staleness (normalised) reaches this",
                                       lo=0.0, hi=1.0)
    min_edge_fraction: float = param(0.15, "Never offload when s6 (distance to the network edge / range) "
                                     "is below this", lo=-1.0, hi=1.0)

    def __post_init__(self):
        validate(self, "HeuristicConfig")


class Heuristic(Policy):
    name = "heuristic"

    def __init__(self, config: HeuristicConfig = HeuristicConfig()):
        self.config = config

    def act(self, observation, info=None):
        s6, stale = float(observation[_S6]), float(observation[_STALE])
        # staleness is 1 before any cloud result: the first rule (offload at start) is the second one
        return CLOUD if stale >= self.config.staleness_threshold and s6 >= self.config.min_edge_fraction \
            else ROBOT

    def explain(self, observation, info=None):
        s6, stale = float(observation[_S6]), float(observation[_STALE])
        if s6 < self.config.min_edge_fraction:
            return [], f"near the network edge (s6 {s6:.2f})"
        if stale >= self.config.staleness_threshold:
            return [], f"cloud map stale ({stale:.2f})"
        return [], f"cloud map fresh ({stale:.2f})"


class LearnedPolicy(Policy):
    """A trained policy file (DQN, Double DQN or PPO) loaded weights-only."""

    def __init__(self, path: str, expected_state_size: int = len(STATE_NAMES)):
        from offload_nav.agents.policy_io import load_policy
        self.path = path
        self.model = load_policy(path, expected_obs_size=expected_state_size)
        self.name = os.path.splitext(os.path.basename(path))[0]

    def act(self, observation, info=None):
        return int(self.model.act(observation))

    def explain(self, observation, info=None):
        """Q-values (DQN, Double DQN) or action probabilities (PPO)."""
        algo = str(self.model.metadata.get("algorithm", "learned"))
        if self.model.metadata.get("output") == "logits" or algo == "ppo":
            scores = [float(v) for v in self.model.probabilities(observation)]
            kind = "p"
        else:
            scores = [float(v) for v in self.model.q_values(observation)]
            kind = "Q"
        a = int(np.argmax(scores))
        return scores, f"{algo}: {'cloud' if a == CLOUD else 'robot'} ({kind} {scores[a]:.3f})"


def make_policy(name: str, robot_range: float = 1.2, heuristic: Optional[HeuristicConfig] = None) -> Policy:
    """A baseline by name, or a learned policy from a file path: absolute, relative to the cwd, or a file
    shipped in the package's models/ (``offload_ddqn.pt``)."""
    if name == "all-robot":
        return AllRobot()
    if name == "all-cloud":
        return AllCloud()
    if name == "oracle":
        return Oracle(robot_range)
    if name == "heuristic":
        return Heuristic(heuristic or HeuristicConfig())
    if name.endswith(".pt") or os.sep in name or os.path.exists(name):
        return LearnedPolicy(str(resolve(name, "models")))
    raise ValueError(f"unknown policy {name!r}: expected one of {', '.join(BASELINES)} or a policy file (.pt)")
