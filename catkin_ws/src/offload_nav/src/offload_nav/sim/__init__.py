"""The simulated robot: the pybullet world, the Jackal base, odometry and the lidar (no ROS)."""
