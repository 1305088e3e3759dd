# Energy model and temperature throttling of the cost accounting (offload_nav.offload.costs)
# Defaults of offload_nav.offload.costs.CostConfig; a test checks that this file and the dataclass agree.

# Robot computer power at idle, W [>= 0.0; <= 10000.0]
idle_power: 10.0
# Robot computer power at full load, W (>= idle_power) [>= 0.0; <= 10000.0]
max_power: 35.0
# CPU load of on-board mapping with the 1.2 m scan (Table 1.1: 25 %) [>= 0.0; <= 1.0]
robot_scan_load: 0.25
# Extra CPU load while offloading (Table 1.1: 10 %) [>= 0.0; <= 1.0]
offload_load: 0.1
# Radio energy per bit carried, nJ [>= 0.0; <= 1000000.0]
radio_nj_per_bit: 10.0
# Robot SLAM slow-down per degree C beyond the deadband [>= 0.0; <= 100.0]
throttle_per_degree: 0.05
# Degrees C around T_opt without throttling [>= 0.0; <= 1000.0]
throttle_deadband: 5.0
