# Offloading reward weights (thesis eq. 2.6); priority presets override them
# Defaults of offload_nav.offload.mdp.RewardConfig; a test checks that this file and the dataclass agree.

# Weight preset: awareness, balance or cloud_efficiency (the thesis' NavigationEnvROS priority); custom keeps the values below [one of awareness, balance, cloud_efficiency, custom]
priority: balance
# Penalty per collision [>= 0.0; <= 1000000.0]
w_collision: 10.0
# Reward per metre of progress toward the goal (penalty if receding) [>= 0.0; <= 1000000.0]
w_distance: 1.0
# Penalty per second of the episode [>= 0.0; <= 1000000.0]
w_time: 0.1
# Penalty per step for computation, times scan_computation / (beams x max range): a 12 m cloud step costs about 10x a 1.2 m robot step [>= 0.0; <= 1000000.0]
w_compute: 0.05
# Penalty per cloud query (also when the link is down) [>= 0.0; <= 1000000.0]
w_cloud_query: 0.2
# Penalty per step while the cloud map is stale [>= 0.0; <= 1000000.0]
w_stale: 0.2
# The cloud map is stale this many seconds after its stamp [>= 0.0; <= 1000000.0]
stale_after: 10.0
# ... or once the robot is this far from where the cloud last scanned, m (it went over the cloud-scanned area) [>= 0.0; <= 1000000.0]
stale_distance: 8.0
# Offload benefit per m^2 of map gained from a cloud result (eq. 2.6) [>= 0.0; <= 1000000.0]
k1: 0.05
# |T - T_opt| below this, deg C, counts as this (guards eq. 2.6's division at T = T_opt) [>= 1e-06; <= 1000.0]
temperature_floor: 1.0
# Reward for reaching the goal [>= 0.0; <= 1000000.0]
w_goal: 10.0
