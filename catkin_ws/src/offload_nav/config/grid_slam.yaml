# grid_slam node-level ~params (launch sets publish_tf per instance)
# Defaults of offload_nav.slam.node_config.GridSlamNodeConfig; a test checks that this file and the dataclass agree.

# Minimum sim seconds between two published maps [>= 0.0; <= 3600.0]
map_update_interval: 1.0
# Publish map -> odom (robot_slam: true; cloud_slam: false)
publish_tf: false
# Rate of the map -> odom tf, Hz, so tf never goes stale [>= 1.0; <= 1000.0]
tf_rate: 20.0
# Frame of the published map and pose
map_frame: map
# Odometry frame (tf odom -> base_link gives the odometry)
odom_frame: odom
# Robot base frame
base_frame: base_link
# Seconds to wait for odometry tf at a scan's stamp before dropping it [>= 0.0; <= 60.0]
tf_timeout: 0.5
# OccupancyGrid data: probabilistic (-1, 0..100) or trinary (-1, 0, 100 like gmapping) [one of probabilistic, trinary]
map_encoding: probabilistic
# Stem of the PGM + YAML written by ~save_map (default ~/.ros/<node name>_map)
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
