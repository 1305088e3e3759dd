# navigator ~params: stuck detection and recovery behaviours
# Defaults of offload_nav.nav.recovery.RecoveryConfig; a test checks that this file and the dataclass agree.

# Seconds without a valid local trajectory before a recovery (move_base's name) [>= 0.0; <= 3600.0]
controller_patience: 3.0
# Seconds of failed planning before the goal ends with NO_PATH (move_base's name); 0 ends it at the first failure [>= 0.0; <= 3600.0]
planner_patience: 5.0
# Seconds within which the robot must move oscillation_distance, else a recovery; 0 disables (move_base's name) [>= 0.0; <= 3600.0]
oscillation_timeout: 10.0
# Metres the robot must move within oscillation_timeout [>= 0.0; <= 100.0]
oscillation_distance: 0.3
# Seconds without progress toward the goal before the goal fails [> 0.0; <= 1000000.0]
progress_timeout: 60.0
# Decrease of the distance to the goal along the plan, m, that counts as progress [> 0.0; <= 100.0]
progress_distance: 0.3
# Recoveries without progress before the goal fails [>= 0; <= 1000]
max_recoveries: 6
# Behaviours run in turn when stuck: backoff, rotate
recovery_behaviors: [backoff, rotate]
# Reverse speed of the back-off, m/s [> 0.0; <= 5.0]
backoff_speed: 0.2
# Distance of the back-off, m [> 0.0; <= 10.0]
backoff_distance: 0.3
# Turn rate of the rotate recovery, rad/s [> 0.0; <= 20.0]
rotate_speed: 1.0
# Angle of the rotate recovery, rad (a full turn shows the surroundings to SLAM) [> 0.0; <= 20.0]
rotate_angle: 6.283185307179586
