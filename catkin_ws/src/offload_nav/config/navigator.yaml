# navigator ~params: replanning (the move_base drop-in of offload_nav.nav.navigator)
# Defaults of offload_nav.nav.navigator.NavigatorConfig; a test checks that this file and the dataclass agree.

# Periodic replanning rate, Hz; 0 replans only when needed (map changed under the path, path blocked, after a recovery) as move_base's default [>= 0.0; <= 100.0]
planner_frequency: 0.0
# Replan when a new map changes the cost of the remaining path
replan_on_map_change: true
# A replan that is not forced (map change, periodic) switches routes only when the new one is this fraction cheaper than following the current path; 0 always takes the new plan (the kept route's potential is stale, which can trap the DWA) [>= 0.0; <= 0.99]
switch_hysteresis: 0.0
# Length of the remaining path, m, checked for blocking and changes on each new map (0: all of it) [>= 0.0; <= 10000.0]
lookahead_check: 6.0
# Goals farther than this, m, from the map (or the robot) are refused: the costmap must cover robot and goal [>= 1.0; <= 100000.0]
max_goal_distance: 200.0
