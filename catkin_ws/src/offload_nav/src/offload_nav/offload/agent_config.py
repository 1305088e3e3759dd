"""Parameters of the offload_agent node (ROS-free, so config/offload_agent.yaml can mirror them)."""
from __future__ import annotations

from dataclasses import dataclass

from offload_nav.core.params import param, validate


@dataclass
class OffloadAgentConfig:
    """``~params`` of offload_agent; the state's normalisations are those of mdp.StateConfig."""
    policy: str = param("heuristic", "all-robot, all-cloud, oracle, oracle-range, heuristic, or a policy file "
                        "(.pt; relative paths are looked up in the package's models/)")
    decision_rate: float = param(1.0, "Decisions per sim second (the training env's decision_period is "
                                 "1 / this)", lo=0.01, hi=100.0)
    world: str = param("dead_end.yaml", "World file: its temperature optimum (state s3) and access point "
                       "(markers)")
    robot_range: float = param(1.2, "Range of the robot's own scans, m (the oracle's threshold)",
                               lo=0.1, hi=100.0)
    cloud_range: float = param(12.0, "Range of the full scan, m: the longest range a step can choose",
                               lo=0.1, hi=100.0)
    ranges: list = param([], "Scan ranges the policy's actions index, m, increasing (ranges within "
                         "robot_range run on board, longer ones are cloud queries at that range); [] = the "
                         "ranges a policy file was trained on, else the thesis' two [robot_range, cloud_range]")
    oracle_margin: float = param(0.5, "oracle-range scans min(d + this, cloud_range), d the true range "
                                 "ahead, m", lo=0.0, hi=100.0)
    map_frame: str = param("map", "Frame of the robot pose, the goal and the markers")
    base_frame: str = param("base_link", "Robot base frame")
    trajectory_points: int = param(5000, "Most trajectory points kept in the markers", lo=10, hi=1000000)
    panel_text_size: float = param(0.0, "Text height of the decision panel in ~markers, m; 0: the world's longer "
                                        "side / 60 (legible in rviz's view of the whole world)", lo=0.0, hi=100.0)
    warn_period: float = param(5.0, "Seconds between repeated warnings", lo=0.1, hi=3600.0)
    link_timeout: float = param(3.0, "link_state older than this, s (sim time), counts as the link down: "
                                "the robot action is taken, as when the link is down or the cloud unavailable",
                                lo=0.1, hi=3600.0)
    max_override: float = param(3600.0, "Longest operator override a command may ask for, s (sim time); a "
                                "longer one is refused (0 = until released is always allowed)", lo=1.0, hi=1.0e6)
    corrections_log: str = param("offload_nav/corrections.jsonl", "JSONL log of the decisions an operator "
                                 "override held on and disagreed with the policy, and their outcomes; a "
                                 "relative path is under ROS_HOME (~/.ros); '' = not recorded")
    goal_tolerance: float = param(0.5, "Within this of the goal, m (the robot's estimate), a corrected step "
                                  "ends the episode in its outcome and earns the goal reward (the env's "
                                  "goal_tolerance)", lo=0.05, hi=10.0)

    def __post_init__(self):
        validate(self, "OffloadAgentConfig")


@dataclass
class OperatorMarkerConfig:
    """``~params`` of operator_marker: the interactive marker in rviz that sends the operator's override."""
    agent: str = param("offload_agent", "The offload agent whose ~set_operator the menu calls (relative names "
                       "resolve in the node's namespace)")
    base_frame: str = param("base_link", "Robot base frame the marker rides on (rviz follows it through tf)")
    reason: str = param("rviz menu", "The reason sent with the menu's commands")
    service_timeout: float = param(2.0, "Wall seconds to wait for ~set_operator before a menu command is "
                                   "dropped with a warning", lo=0.1, hi=60.0)

    def __post_init__(self):
        validate(self, "OperatorMarkerConfig")
