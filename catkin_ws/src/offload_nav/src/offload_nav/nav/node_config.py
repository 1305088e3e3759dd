"""Node-level parameters of the navigator node (ROS-free, so config/navigator_node.yaml can mirror them)."""
from __future__ import annotations

from dataclasses import dataclass

from offload_nav.core.params import param, validate


@dataclass
class NavigatorNodeConfig:
    """Node-level ``~params`` of navigator (the core's are those of NavigatorConfig, CostmapConfig,
    PlannerConfig, DWAConfig and RecoveryConfig)."""
    global_frame: str = param("map", "Frame of the map, the plans and the goals (tf global_frame -> "
                                     "robot_base_frame gives the pose; 'odom' works before SLAM runs)")
    robot_base_frame: str = param("base_link", "Robot base frame")
    transform_tolerance: float = param(0.5, "A robot pose from tf older than this, s, stops the robot",
                                       lo=0.0, lo_open=True, hi=60.0)
    map_timeout: float = param(0.0, "A map older than this, s (receipt time), stops the robot; 0: never",
                               lo=0.0, hi=3600.0)
    publish_markers: bool = param(True, "Publish ~trajectories (visualization_msgs/MarkerArray) with the "
                                        "DWA's scored trajectories")
    marker_trajectories: int = param(60, "Trajectories drawn in ~trajectories at most (evenly chosen)",
                                     lo=1, hi=10000)
    goal_text_size: float = param(0.5, "Height of the goal's text label in ~goal_marker, m (legible in a view "
                                       "of the whole world)", lo=0.01, hi=100.0)
    warn_period: float = param(5.0, "Seconds between repeated warnings (malformed goals and maps, tf)",
                               lo=0.1, hi=3600.0)

    def __post_init__(self):
        validate(self, "NavigatorNodeConfig")
