"""Node-level parameters of the grid_slam node (ROS-free, so config/grid_slam.yaml can mirror them)."""
from __future__ import annotations

import re
from dataclasses import dataclass

from offload_nav.core.params import ConfigError, param, validate

_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*")


@dataclass
class GridSlamNodeConfig:
    """Node-level ``~params`` of grid_slam (the SLAM core's own are those of SlamConfig)."""
    map_update_interval: float = param(1.0, "Minimum sim seconds between two published maps",
                                       lo=0.0, hi=3600.0)
    private_topics: bool = param(False, "true: map, map_metadata and dynamic_map in the node's private "
                                        "namespace (~map, ...: the offloading graph's robot_slam and "
                                        "cloud_slam); false: map, map_metadata, dynamic_map as gmapping has them")
    publish_tf: bool = param(True, "Publish map -> odom (as gmapping does; the offloading graph's cloud_slam: "
                                   "false)")
    tf_rate: float = param(20.0, "Rate of the map -> odom tf, Hz, so tf never goes stale", lo=1.0, hi=1000.0)
    map_frame: str = param("map", "Frame of the published map and pose")
    odom_frame: str = param("odom", "Odometry frame (tf odom -> base_link gives the odometry)")
    base_frame: str = param("base_link", "Robot base frame")
    tf_timeout: float = param(0.5, "Wall seconds to wait for odometry tf at a scan's stamp before dropping it",
                              lo=0.0, hi=60.0)
    map_encoding: str = param("trinary", "OccupancyGrid data: trinary (-1 unknown, 100 where p > occ_thresh, "
                                         "else 0: gmapping's) or probabilistic (-1, 0..100: the offloading "
                                         "graph's)", choices=("trinary", "probabilistic"))
    occ_thresh: float = param(0.25, "trinary map: a known cell is occupied (100) when its occupancy "
                                    "probability is above this, else free (0); gmapping's default",
                              lo=0.0, hi=1.0)
    max_usable_range: float = param(0.0, "Beams are cropped to this range, m (gmapping's maxUrange): farther "
                                         "ones clear free space up to it and mark nothing; 0 = each scan's "
                                         "range_max", lo=0.0, hi=1000.0)
    process_all: bool = param(False, "Queue every scan and process them all in order, never skipping one "
                                     "(a log); false: a node slower than its scans keeps the newest (a live "
                                     "robot)")
    bag: str = param("", "A log to map (a bag with scan, /tf, /tf_static as log2bag writes): the node reads it "
                         "itself, every message in order at its own speed, republishes its scan, tf and "
                         "clock (rviz), and keeps the map when done; single-robot mode only; empty: scans "
                         "from the scan topic")
    map_file: str = param("", "Stem of the PGM + YAML written by ~save_map; empty = "
                              "$ROS_HOME/<node name>_map (ROS_HOME defaults to ~/.ros); a relative stem is "
                              "under ROS_HOME")
    save_map_on_shutdown: bool = param(False, "Write the map to map_file when the node shuts down")
    clients: list = param([], "Multi-client server: namespaces of the robots served (e.g. [robot1, robot2]), one "
                              "SLAM instance each; [] = one robot on the 'scan' topic, outputs in ~")
    client_scan_topic: str = param("cloud/scan", "Multi-client: each client's scans, <client>/<this> "
                                                 "(cloud_link's cloud side)")
    client_namespace: str = param("cloud_slam", "Multi-client: each client's map, pose, timing topics and "
                                                "services go to <client>/<this>/ (where cloud_link and a "
                                                "per-robot cloud_slam have them)")
    client_frame_prefix: str = param("{client}/", "Multi-client: prefix of each client's map, odom and base "
                                                  "frames; {client} is the namespace (jackal_sim's frame_prefix)")

    def __post_init__(self):
        validate(self, "GridSlamNodeConfig")
        self.check_clients("GridSlamNodeConfig")
        if self.bag and self.clients:
            raise ConfigError("GridSlamNodeConfig: parameter 'bag' maps one robot's log: not with 'clients'")

    def check_clients(self, source: str) -> None:
        """Client names must be distinct, non-empty ROS names; raises ConfigError naming the bad one."""
        seen = set()
        for c in self.clients:
            name = c.strip("/") if isinstance(c, str) else c
            if not isinstance(name, str) or not _NAME.fullmatch(name):
                raise ConfigError(f"{source}: parameter 'clients': {c!r} is not a namespace name "
                                  "(letters, digits, _ and /, starting with a letter)")
            if name in seen:
                raise ConfigError(f"{source}: parameter 'clients': {c!r} is listed twice")
            seen.add(name)
        try:
            self.client_frame_prefix.format(client="robot1")
        except (KeyError, IndexError, ValueError) as exc:
            raise ConfigError(f"{source}: parameter 'client_frame_prefix' = {self.client_frame_prefix!r}: "
                              f"only {{client}} may be substituted ({exc})") from exc

    def client_names(self) -> list[str]:
        """The clients without leading or trailing slashes."""
        return [c.strip("/") for c in self.clients]
