# Normalisations of the offloading state (offload_nav.offload.mdp)
# Defaults of offload_nav.offload.mdp.StateConfig; a test checks that this file and the dataclass agree.

# s1 divisor: the lidar's maximum range, m [>= 0.1; <= 100.0]
max_laser_range: 12.0
# s1 and the oracle's true front range: half width of the front sector, degrees (60 in all) [>= 1.0; <= 180.0]
front_half_angle_deg: 30.0
# s2 divisor: the base's maximum speed, m/s [>= 0.01; <= 20.0]
max_speed: 2.0
# s3 divisor: degrees C from T_opt that map to +-1 [>= 0.1; <= 1000.0]
temperature_scale: 25.0
# s4 divisor: distances to the goal at or beyond it map to 1, m [>= 0.1; <= 10000.0]
goal_distance_scale: 25.0
# information_gain divisor: m^2 newly known in one step that map to 1 [>= 0.01; <= 1000000.0]
gain_scale: 10.0
# cloud_staleness divisor: s since the last cloud map that map to 1 [>= 0.1; <= 1000000.0]
staleness_scale: 30.0
# known_fraction_near radius, m (map_fusion's feature_radius) [>= 0.05; <= 100.0]
feature_radius: 3.0
