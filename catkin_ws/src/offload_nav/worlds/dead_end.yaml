# dead_end: the thesis' key scenario. The straight line from the start toward the goal runs into a
# 2 m wide, 7 m deep corridor (x 5..12, y 6..8) whose far end is closed by the west wall of the
# goal's enclosure. A robot with the on-board 1.2 m laser drives into the corridor and only
# discovers at its end that it is a dead end, then has to back out. An offloaded 12 m scan from the
# start already sees the corridor's back wall (9.5 m away), so the planner takes the real route at
# once: around the north (or south) of the enclosure and into it through its open east side
# (a U-shaped wall around the goal, opening away from the start).
# The access point sits next to the start (range 18 m); a hot zone (a machine) on the northern
# route makes the temperature-aware cost prefer the southern one.
name: dead_end
bounds: [0.0, 0.0, 20.0, 14.0]
walls:                      # [x1, y1, x2, y2, thickness?]
  - [5.0, 6.0, 12.0, 6.0]   # corridor, south side
  - [5.0, 8.0, 12.0, 8.0]   # corridor, north side
  - [12.0, 3.0, 12.0, 11.0] # enclosure west wall = the corridor's dead end
  - [12.0, 3.0, 17.0, 3.0]  # enclosure south wall
  - [12.0, 11.0, 17.0, 11.0] # enclosure north wall
boxes:
  - [3.0, 11.5, 1.2, 0.8, 0.0]
  - [8.5, 2.0, 1.0, 1.0, 0.4]
cylinders:
  - [7.0, 10.5, 0.3]
  - [15.0, 1.5, 0.25]
start: [2.5, 7.0, 0.0]
goal: [15.0, 7.0]
network:
  access_point: [2.0, 7.0]
  range: 18.0
  bandwidth: 20.0e+6
  tx_power: 0.1
  path_loss_exponent: 3.0
  noise_power: 1.0e-10
temperature:
  ambient: 25.0
  optimal: 25.0
  zones:
    - {center: [14.5, 12.5], radius: 1.5, celsius: 48.0}
