# navigator ~params: the costmap (costmap_2d's inflation of the Jackal footprint)
# Defaults of offload_nav.nav.costmap.CostmapConfig; a test checks that this file and the dataclass agree.

# Footprint length along x, m, before padding (jackal_navigation: 0.42) [> 0.0; <= 10.0]
footprint_length: 0.42
# Footprint width along y, m, before padding (jackal_navigation: 0.33) [> 0.0; <= 10.0]
footprint_width: 0.33
# Padding added on every side of the footprint, m (covers the 0.508 x 0.43 m chassis) [>= 0.0; <= 2.0]
footprint_padding: 0.1
# Padding of the footprint the local planner checks instead when no trajectory clears the full padding (the robot may use the margin, not its chassis, to leave a tight spot), m [>= 0.0; <= 2.0]
escape_padding: 0.05
# Distance from an obstacle within which cells get a cost, m. jackal_navigation's 0.30 is below the padded footprint's circumscribed radius (0.41): plans then hug convex corners where the turning robot wedges [>= 0.0; <= 10.0]
inflation_radius: 0.55
# Exponential decay rate of the inflation cost beyond the inscribed radius, 1/m (costmap_2d: 10) [>= 0.0; <= 1000.0]
cost_scaling_factor: 10.0
# Occupancy values (0..100) at or above this are obstacles (map_server's occupied_thresh 0.65) [>= 1; <= 100]
lethal_threshold: 65
# Cost (0..252) of an unknown cell: traversable, mildly avoided [>= 0; <= 252]
unknown_cost: 20
# Heading bins of the footprint collision stack (configuration space) [>= 4; <= 360]
heading_bins: 32
# Unknown space kept around the robot and the goal beyond the map's extent, m [>= 0.0; <= 100.0]
unknown_margin: 3.0
