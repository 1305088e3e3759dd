"""The offloading baselines, on the package's one interface (:class:`offload_nav.core.policy.Policy`).

Baselines of the thesis (section 3.4.7) and its heuristic (section 3.4.6):

* ``all-robot``: always 0 (map on board with the 1.2 m scan).
* ``all-cloud``: always 1.
* ``oracle``: knows the true range to the nearest obstacle ahead (``info["true_front_range"]``, from
  the full 12 m sensor reading) and picks one of the two actions: the robot scan when the obstacle is
  within the robot's range, otherwise the cloud (a binary oracle: it processes the whole 12 m scan
  whenever the obstacle is beyond 1.2 m).
* ``oracle-range``: the thesis' oracle (section 3.4.7: it "is aware of the range to the nearest
  obstacle ahead and only scans a bit beyond this known range"): a scan of range
  min(d + margin, 12 m) (a :class:`ScanRange`), on the robot when that is within its range, in the
  cloud otherwise. ``margin`` 0.5 m: the distance the navigator can drive in one decision (0.5 m/s x
  1 s), so the range scanned still reaches the obstacle's distance at the start of the step when the
  step ends; it is also about the costmap's inflation radius (0.55 m), so the obstacle's inflated
  area is mapped.
* ``heuristic``: offload at the start, then whenever the cloud staleness passes a threshold, and
  never when close to the network edge.

Learned policies (DQN, Double DQN, PPO) are loaded from a policy file by :func:`make_policy`.

``true-map`` is not an offloading policy but the reference the others are measured against: run in an
env whose ``map_source`` is ``true`` (evaluate does that for it), the navigator plans on the world's
exact grid from the true pose, with no SLAM and nothing offloaded; its time to goal is what any map
could give.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Optional

from offload_nav.core.params import param, validate
from offload_nav.core.paths import resolve
from offload_nav.core.policy import Policy
from offload_nav.offload.actions import ScanRange
from offload_nav.offload.mdp import CLOUD, ROBOT, STATE_NAMES, StateConfig

_S6 = STATE_NAMES.index("s6_network_edge")
_STALE = STATE_NAMES.index("cloud_staleness")

BASELINES = ("all-robot", "all-cloud", "oracle", "oracle-range", "heuristic")
REFERENCES = ("true-map",)
"""Not offloading policies: the floor the offloading policies are measured against (listed apart)."""


def _true_front_range(info) -> float:
    if info is None or "true_front_range" not in info:
        raise ValueError("the oracle policies need info['true_front_range'] (the true range ahead)")
    return float(info["true_front_range"])


class AllRobot(Policy):
    name = "all-robot"

    def act(self, observation, info=None):
        return ROBOT

    def explain(self, observation, info=None):
        return [], "always robot"


class TrueMap(Policy):
    """The true-map reference (see the module docstring): its action is ignored, the env offloads
    nothing and runs no SLAM."""
    name = "true-map"
    map_source = "true"

    def act(self, observation, info=None):
        return ROBOT

    def explain(self, observation, info=None):
        return [], "the true map: no SLAM, no offloading"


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
        return ROBOT if _true_front_range(info) + self.margin <= self.robot_range else CLOUD

    def explain(self, observation, info=None):
        r = float((info or {}).get("true_front_range", math.nan))
        a = self.act(observation, info) if info and "true_front_range" in info else ROBOT
        return [], f"obstacle ahead at {r:.2f} m: {'within' if a == ROBOT else 'beyond'} the robot's range"


class OracleRange(Policy):
    """The thesis' oracle (module docstring): a :class:`ScanRange` of min(d + margin, cloud_range)."""
    name = "oracle-range"

    def __init__(self, robot_range: float = 1.2, cloud_range: float = 12.0, margin: float = 0.5):
        if not (math.isfinite(margin) and margin >= 0.0):
            raise ValueError(f"oracle-range: margin must be >= 0 m, got {margin!r}")
        self.robot_range, self.cloud_range, self.margin = robot_range, cloud_range, margin

    def scan_range(self, info) -> float:
        d = _true_front_range(info)     # inf: nothing ahead within the sensor's range
        return min(d + self.margin, self.cloud_range)

    def act(self, observation, info=None):
        return ScanRange(self.scan_range(info))

    def explain(self, observation, info=None):
        r = self.scan_range(info)
        where = "robot" if r <= self.robot_range + 1e-9 else "cloud"
        d = float(info["true_front_range"])
        ahead = f"obstacle ahead at {d:.2f} m" if math.isfinite(d) else "nothing ahead"
        return [], f"{ahead}: {where} scan of {r:.2f} m"


@dataclass
class HeuristicConfig:
    """The thesis' heuristic policy (section 3.4.6), used to warm-start the replay buffer too."""
    staleness_threshold: float = param(0.33, "Offload when cloud_staleness (normalised) reaches this",
                                       lo=0.0, hi=1.0)
    min_edge_fraction: float = param(0.15, "Never offload when s6 (distance to the network edge / range) "
                                     "is below this", lo=-1.0, hi=1.0)
    cloud_action: int = param(1, "The action it offloads with (1: the cloud; with several ranges, the "
                              "index of the one it queries)", lo=1, hi=1000)

    def __post_init__(self):
        validate(self, "HeuristicConfig")


class Heuristic(Policy):
    name = "heuristic"
    rule_features = ("cloud_staleness", "s6_network_edge")
    """The state features its rule reads (explanations list them)."""

    def __init__(self, config: HeuristicConfig = HeuristicConfig()):
        self.config = config

    def act(self, observation, info=None):
        s6, stale = float(observation[_S6]), float(observation[_STALE])
        # staleness is 1 before any cloud result: the first rule (offload at start) is the second one
        return self.config.cloud_action if stale >= self.config.staleness_threshold and \
            s6 >= self.config.min_edge_fraction else ROBOT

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
        from offload_nav.agents.policy_io import PolicyFileError, load_policy
        self.path = path
        self.model = load_policy(path, expected_obs_size=expected_state_size)
        self.name = os.path.splitext(os.path.basename(path))[0]
        self.state_config = StateConfig()     # the node sets its own: the explanations' units
        ranges = (self.model.metadata.get("extra") or {}).get("ranges")
        if ranges:
            self.ranges = tuple(float(r) for r in ranges)
        n = len(self.ranges) if self.ranges else 2
        if self.model.n_actions != n:
            raise PolicyFileError(path, f"has {self.model.n_actions} actions but its ranges "
                                  f"{list(self.ranges) if self.ranges else '(none: robot and cloud)'} give {n}")

    def act(self, observation, info=None):
        return int(self.model.act(observation))

    def explain(self, observation, info=None):
        """Q-values (DQN, Double DQN) or action probabilities (PPO), and the decision explained by
        :func:`offload_nav.offload.explain.explain_decision`: the action, the features that pushed it
        most and the margin ("cloud: goal 9.8 m ahead, ... (ddqn, margin 0.21)"; a PPO margin is in
        logits). ``state_config``: the normalisations its phrases denormalise with."""
        from offload_nav.offload.explain import explain_decision
        e = explain_decision(self, observation, info, config=self.state_config)
        if self.model.output == "logits":
            return [float(v) for v in self.model.probabilities(observation)], e.text
        return e.scores, e.text


def make_policy(name: str, robot_range: float = 1.2, heuristic: Optional[HeuristicConfig] = None,
                cloud_range: float = 12.0, oracle_margin: float = 0.5) -> Policy:
    """A baseline by name, or a learned policy from a file path: absolute, relative to the cwd, or a file
    shipped in the package's models/ (``offload_ddqn.pt``)."""
    if name == "all-robot":
        return AllRobot()
    if name == "all-cloud":
        return AllCloud()
    if name == "oracle":
        return Oracle(robot_range)
    if name == "oracle-range":
        return OracleRange(robot_range, cloud_range, oracle_margin)
    if name == "heuristic":
        return Heuristic(heuristic or HeuristicConfig())
    if name == "true-map":
        return TrueMap()
    if name.endswith(".pt") or os.sep in name or os.path.exists(name):
        return LearnedPolicy(str(resolve(name, "models")))
    raise ValueError(f"unknown policy {name!r}: expected one of {', '.join(BASELINES + REFERENCES)} or a policy "
                     "file (.pt)")
