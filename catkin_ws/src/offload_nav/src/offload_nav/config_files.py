"""Which config/*.yaml file mirrors which config dataclass."""
from .jackal_sim import SimConfig
from .scan import ClipperConfig

CONFIG_FILES = {
    "jackal_sim.yaml": (SimConfig, "jackal_sim node ~params: the pybullet Jackal, its lidar and odometry"),
    "scan_clipper.yaml": (ClipperConfig, "scan_clipper node ~params (launch sets max_range per instance)"),
}
