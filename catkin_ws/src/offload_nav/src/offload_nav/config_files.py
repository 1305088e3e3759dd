"""Which config/*.yaml file mirrors which config dataclass."""
from .fusion import FusionConfig
from .jackal_sim import SimConfig
from .network import LinkConfig
from .scan import ClipperConfig
from .slam import SlamConfig
from .slam_node_config import GridSlamNodeConfig

CONFIG_FILES = {
    "jackal_sim.yaml": (SimConfig, "jackal_sim node ~params: the pybullet Jackal, its lidar and odometry"),
    "cloud_link.yaml": (LinkConfig, "cloud_link node ~params: the robot <-> cloud wireless link (thesis eq. 2.4); "
                                    "the world's network section gives the access point, range and may override "
                                    "the channel"),
    "map_fusion.yaml": (FusionConfig, "map_fusion node ~params: the fused map /map and its MapFeatures"),
    "slam.yaml": (SlamConfig, "SLAM core parameters shared by robot_slam and cloud_slam (grid_slam ~params); "
                              "MRPT's own options are in config/slam_<method>.ini"),
    "grid_slam.yaml": (GridSlamNodeConfig, "grid_slam node-level ~params (launch sets publish_tf per instance)"),
    "scan_clipper.yaml": (ClipperConfig, "scan_clipper node ~params (launch sets max_range per instance)"),
}
