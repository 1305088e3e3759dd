# grid_slam node-level ~params (launch sets publish_tf per instance)
# Defaults of offload_nav.slam.node_config.GridSlamNodeConfig; a test checks that this file and the dataclass agree.

# Minimum sim seconds between two published maps [>= 0.0; <= 3600.0]
map_update_interval: 1.0
# true: map, map_metadata and dynamic_map in the node's private namespace (~map, ...: the offloading graph's robot_slam and cloud_slam); false: map, map_metadata, dynamic_map as gmapping has them
private_topics: false
# Publish map -> odom (as gmapping does; the offloading graph's cloud_slam: false)
publish_tf: true
# Rate of the map -> odom tf, Hz, so tf never goes stale [>= 1.0; <= 1000.0]
tf_rate: 20.0
# Frame of the published map and pose
map_frame: map
# Odometry frame (tf odom -> base_link gives the odometry)
odom_frame: odom
# Robot base frame
base_frame: base_link
# Wall seconds to wait for odometry tf at a scan's stamp before dropping it [>= 0.0; <= 60.0]
tf_timeout: 0.5
# OccupancyGrid data: trinary (-1 unknown, 100 where p > occ_thresh, else 0: gmapping's) or probabilistic (-1, 0..100: the offloading graph's) [one of trinary, probabilistic]
map_encoding: trinary
# trinary map: a known cell is occupied (100) when its occupancy probability is above this, else free (0); gmapping's default [>= 0.0; <= 1.0]
occ_thresh: 0.25
# Beams are cropped to this range, m (gmapping's maxUrange): farther ones clear free space up to it and mark nothing; 0 = each scan's range_max [>= 0.0; <= 1000.0]
max_usable_range: 0.0
# Queue every scan and process them all in order, never skipping one (a log); false: a node slower than its scans keeps the newest (a live robot)
process_all: false
# A log to map (a bag with scan, /tf, /tf_static as log2bag writes): the node reads it itself, every message in order at its own speed, republishes its scan, tf and clock (rviz), and keeps the map when done; single-robot mode only; empty: scans from the scan topic
bag: ''
# Stem of the PGM + YAML written by ~save_map; empty = $ROS_HOME/<node name>_map (ROS_HOME defaults to ~/.ros); a relative stem is under ROS_HOME
map_file: ''
# Write the map to map_file when the node shuts down
save_map_on_shutdown: false
# Multi-client server: namespaces of the robots served (e.g. [robot1, robot2]), one SLAM instance each; [] = one robot on the 'scan' topic, outputs in ~
clients: []
# Multi-client: each client's scans, <client>/<this> (cloud_link's cloud side)
client_scan_topic: cloud/scan
# Multi-client: each client's map, pose, timing topics and services go to <client>/<this>/ (where cloud_link and a per-robot cloud_slam have them)
client_namespace: cloud_slam
# Multi-client: prefix of each client's map, odom and base frames; {client} is the namespace (jackal_sim's frame_prefix)
client_frame_prefix: '{client}/'
