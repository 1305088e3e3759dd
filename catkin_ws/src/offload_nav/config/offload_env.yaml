# OffloadNavEnv options: the fast ROS-free training env (offload_nav.offload.env)
# Defaults of offload_nav.offload.env.EnvConfig; a test checks that this file and the dataclass agree.

# World files; each episode draws one (names in worlds/ or paths)
worlds: [dead_end.yaml]
# Sim seconds one offloading decision is held [>= 0.1; <= 60.0]
decision_period: 1.0
# Sim seconds before the episode is truncated [>= 1.0; <= 36000.0]
max_episode_time: 150.0
# The robot believes it arrived within this distance of the goal (its own map-frame estimate; the navigator's xy_goal_tolerance) [>= 0.05; <= 10.0]
goal_tolerance: 0.5
# Evaluation: the episode is a success if the TRUE distance to the goal is within this when it ends (the robot's estimate can be off) [>= 0.05; <= 10.0]
success_radius: 1.0
# Range of the robot's own scans, m [>= 0.2; <= 100.0]
robot_range: 1.2
# Range of the offloaded scans, m [>= 0.2; <= 100.0]
cloud_range: 12.0
# Scan ranges the policy chooses among, m, increasing (one action each): those within robot_range are mapped on board, longer ones are cloud queries at that range; [] = the thesis' two actions, [robot_range, cloud_range]
ranges: []
# Lidar beams per revolution [>= 8; <= 100000]
beams: 720
# Simulation rate, Hz (the lidar runs at 10 Hz) [>= 10.0; <= 1000.0]
sim_rate: 20.0
# Sim seconds between robot-map snapshots fused for the planner (robot_slam's map_update_interval) [>= 0.05; <= 10.0]
map_interval: 1.0
# Cloud SLAM publishes a map with the first scan stamped this long, s, after its last map (cloud_slam's map_update_interval) [>= 0.1; <= 60.0]
cloud_map_interval: 1.0
# Robot SLAM back-end [one of icp, rbpf]
slam_method: icp
# Cloud SLAM back-end [one of icp, rbpf]
cloud_slam_method: icp
# Cloud maps older than this, s, are not fused (map_fusion's) [>= 0.1; <= 1000000.0]
max_cloud_age: 30.0
# Draw start and goal in free space instead of the world's
random_start_goal: false
# With random_start_goal: minimum start-goal distance, m [>= 0.0; <= 1000.0]
min_start_goal_distance: 6.0
# Lidar range noise std, m [>= 0.0; <= 1.0]
sensor_noise: 0.01
# Scale of the simulator's odometry noise (1 = jackal_sim defaults) [>= 0.0; <= 100.0]
odom_noise: 1.0
# Move the access point to a random free spot each episode
randomize_access_point: false
# Random ambient temperature and a random hot zone each episode
randomize_temperature: false
# Override of the world's network range, m (0 keeps it): held-out network conditions [>= 0.0; <= 10000.0]
network_range: 0.0
# Default seed of reset() without a seed [>= 0]
seed: 0
# The planner's map: slam (the robot's and the cloud's SLAM maps fused: the offloading MDP) or true (the world's exact grid and the true pose, no SLAM, nothing offloaded: the true-map reference) [one of slam, true]
map_source: slam
