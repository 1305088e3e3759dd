# SLAM core parameters shared by robot_slam and cloud_slam (grid_slam ~params); MRPT's own options are in config/slam_<method>.ini
# Defaults of offload_nav.slam.grid_slam.SlamConfig; a test checks that this file and the dataclass agree.

# SLAM back-end: icp (scan-to-map ICP, fast), rbpf (gmapping-like particle filter, closes loops) or graph (pose graph with loop closures, MRPT's optimiser) [one of icp, rbpf, graph]
method: icp
# Options .ini file (MRPT's format); empty = config/slam_<method>.ini; relative paths are from the package directory
ini: ''
# ini section of the options
section: MappingApplication
# Grid cell size, m; 0 keeps the ini value [>= 0.0; <= 1.0]
resolution: 0.05
# Initial square grid extent, m (the grid grows anyway); 0 = 20 m [>= 0.0; <= 10000.0]
map_size: 0.0
# rbpf: number of particles; 0 keeps the ini's [>= 0; <= 10000]
particles: 0
# Travel between two scans inserted into the map (keyframes), m, in place of the ini's keyframe_distance (0 = derived from the scan's ranges); < 0 keeps the ini's [>= -1.0; <= 100.0]
keyframe_distance: -1.0
# Rotation between two keyframes, deg, in place of the ini's keyframe_angle_deg; < 0 keeps the ini's [>= -1.0; <= 360.0]
keyframe_angle_deg: -1.0
# Laser position in the base frame, x, m [>= -10.0; <= 10.0]
laser_x: 0.0
# Laser position in the base frame, y, m [>= -10.0; <= 10.0]
laser_y: 0.0
# Laser height in the base frame, m (not used by 2D mapping) [>= -10.0; <= 10.0]
laser_z: 0.0
# Laser yaw in the base frame, rad [>= -3.141592653589793; <= 3.141592653589793]
laser_yaw: 0.0
# Seed of the rbpf's proposal noise, reapplied on every reset [>= 0]
seed: 0
# The map frame starts equal to the odom frame (robot and cloud SLAM share it); false: the first scan's pose is the map origin
origin_at_odom: true
