# navigator ~params: the global planner (navfn-like Dijkstra potential)
# Defaults of offload_nav.nav.global_planner.PlannerConfig; a test checks that this file and the dataclass agree.

# Plan on cells this many costmap cells wide (2: 0.1 m cells on a 0.05 m map) [>= 1; <= 16]
downsample: 2
# Step cost of a cell = 1 + cost_factor * cost / 252 (navfn's COST_FACTOR role): how strongly the plan keeps off obstacles [>= 0.0; <= 100.0]
cost_factor: 3.0
# A goal too close to obstacles is replaced by the nearest traversable cell within this distance, m (navfn's name) [>= 0.0; <= 10.0]
default_tolerance: 0.5
# Cells within this distance of the start that are too close to obstacles are traversable (at the highest cost), so a robot grazing a wall can still plan out, m [>= 0.0; <= 5.0]
start_escape_radius: 0.4
