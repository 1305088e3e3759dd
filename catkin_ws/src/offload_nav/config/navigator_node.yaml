# navigator node-level ~params: frames, tf, markers
# Defaults of offload_nav.nav.node_config.NavigatorNodeConfig; a test checks that this file and the dataclass agree.

# Frame of the map, the plans and the goals (tf global_frame -> robot_base_frame gives the pose; 'odom' works before SLAM runs)
global_frame: map
# Robot base frame
robot_base_frame: base_link
# A robot pose from tf older than this, s, stops the robot [> 0.0; <= 60.0]
transform_tolerance: 0.5
# A map older than this, s (receipt time), stops the robot; 0: never [>= 0.0; <= 3600.0]
map_timeout: 0.0
# Publish ~trajectories (visualization_msgs/MarkerArray) with the DWA's scored trajectories
publish_markers: true
# Trajectories drawn in ~trajectories at most (evenly chosen) [>= 1; <= 10000]
marker_trajectories: 60
# Height of the goal's text label in ~goal_marker, m (legible in a view of the whole world) [>= 0.01; <= 100.0]
goal_text_size: 0.5
# Seconds between repeated warnings (malformed goals and maps, tf) [>= 0.1; <= 3600.0]
warn_period: 5.0
