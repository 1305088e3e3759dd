# open_room: the baseline case. A 14 x 10 m room with a few scattered boxes and cylinders between
# the start (west side) and the goal (east side). With a 1.2 m laser the robot discovers each
# obstacle only when it is nearly on top of it; an offloaded 12 m scan sees the whole room at once,
# so the planner can pick a smooth route from the start. The access point in the middle of the room
# covers everything (range 20 m), so offloading is never cut off here.
name: open_room
bounds: [0.0, 0.0, 14.0, 10.0]
boxes:                      # [cx, cy, size_x, size_y, yaw]
  - [4.5, 3.0, 1.0, 1.0, 0.0]
  - [5.0, 7.2, 1.6, 0.8, 0.3]
  - [8.5, 5.0, 1.0, 2.2, 0.0]
  - [11.0, 8.0, 1.2, 1.2, 0.785]
cylinders:                  # [cx, cy, radius]
  - [6.8, 2.0, 0.3]
  - [7.0, 8.4, 0.4]
  - [10.5, 2.5, 0.25]
  - [3.2, 6.0, 0.35]
  - [11.5, 5.2, 0.3]
start: [1.5, 5.0, 0.0]
goal: [12.5, 5.0]
network:
  access_point: [7.0, 5.0]
  range: 20.0
  bandwidth: 20.0e+6        # Hz
  tx_power: 0.1             # W
  path_loss_exponent: 3.0
  noise_power: 1.0e-10      # W
temperature:
  ambient: 22.0
  optimal: 25.0
  zones: []
