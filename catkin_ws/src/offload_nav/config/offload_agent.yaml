# offload_agent node ~params
# Defaults of offload_nav.offload.agent_config.OffloadAgentConfig; a test checks that this file and the dataclass agree.

# all-robot, all-cloud, oracle, oracle-range, heuristic, or a policy file (.pt; relative paths are looked up in the package's models/)
policy: heuristic
# Decisions per sim second (the training env's decision_period is 1 / this) [>= 0.01; <= 100.0]
decision_rate: 1.0
# World file: its temperature optimum (state s3) and access point (markers)
world: dead_end.yaml
# Range of the robot's own scans, m (the oracle's threshold) [>= 0.1; <= 100.0]
robot_range: 1.2
# Range of the full scan, m: the longest range a step can choose [>= 0.1; <= 100.0]
cloud_range: 12.0
# Scan ranges the policy's actions index, m, increasing (ranges within robot_range run on board, longer ones are cloud queries at that range); [] = the ranges a policy file was trained on, else the thesis' two [robot_range, cloud_range]
ranges: []
# oracle-range scans min(d + this, cloud_range), d the true range ahead, m [>= 0.0; <= 100.0]
oracle_margin: 0.5
# Frame of the robot pose, the goal and the markers
map_frame: map
# Robot base frame
base_frame: base_link
# Most trajectory points kept in the markers [>= 10; <= 1000000]
trajectory_points: 5000
# Text height of the decision panel in ~markers, m; 0: the world's longer side / 60 (legible in rviz's view of the whole world) [>= 0.0; <= 100.0]
panel_text_size: 0.0
# Seconds between repeated warnings [>= 0.1; <= 3600.0]
warn_period: 5.0
# link_state older than this, s (sim time), counts as the link down: the robot action is taken, as when the link is down or the cloud unavailable [>= 0.1; <= 3600.0]
link_timeout: 3.0
# Longest operator override a command may ask for, s (sim time); a longer one is refused (0 = until released is always allowed) [>= 1.0; <= 1000000.0]
max_override: 3600.0
# JSONL log of the decisions an operator override held on and disagreed with the policy, and their outcomes; a relative path is under ROS_HOME (~/.ros); '' = not recorded
corrections_log: offload_nav/corrections.jsonl
# Within this of the goal, m (the robot's estimate), a corrected step ends the episode in its outcome and earns the goal reward (the env's goal_tolerance) [>= 0.05; <= 10.0]
goal_tolerance: 0.5
