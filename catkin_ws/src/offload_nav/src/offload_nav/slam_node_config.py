"""Node-level parameters of the grid_slam node (ROS-free, so config/grid_slam.yaml can mirror them)."""
from __future__ import annotations

from dataclasses import dataclass

from .params import param, validate


@dataclass
class GridSlamNodeConfig:
    """Node-level ``~params`` of grid_slam (the SLAM core's own are those of SlamConfig)."""
    map_update_interval: float = param(1.0, "Minimum sim seconds between two published maps",
                                       lo=0.0, hi=3600.0)
    publish_tf: bool = param(False, "Publish map -> odom (robot_slam: true; cloud_slam: false)")
    tf_rate: float = param(20.0, "Rate of the map -> odom tf, Hz, so tf never goes stale", lo=1.0, hi=1000.0)
    map_frame: str = param("map", "Frame of the published map and pose")
    odom_frame: str = param("odom", "Odometry frame (tf odom -> base_link gives the odometry)")
    base_frame: str = param("base_link", "Robot base frame")
    tf_timeout: float = param(0.5, "Seconds to wait for odometry tf at a scan's stamp before dropping it",
                              lo=0.0, hi=60.0)
    map_encoding: str = param("probabilistic", "OccupancyGrid data: probabilistic (-1, 0..100) or "
                              "trinary (-1, 0, 100 like gmapping)", choices=("probabilistic", "trinary"))
    map_file: str = param("", "Stem of the PGM + YAML written by ~save_map (default ~/.ros/<node name>_map)")
    save_map_on_shutdown: bool = param(False, "Write the map to map_file when the node shuts down")

    def __post_init__(self):
        validate(self, "GridSlamNodeConfig")
