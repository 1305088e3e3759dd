# out_of_range: a 40 x 8 m hall where the route to the goal leaves the access point's range. The
# access point is next to the start (range 15 m) and the goal is 36 m away, so offloading works for
# the first part of the way and then the robot must fall back to on-board processing (1.2 m
# laser). Staggered walls force a slalom and boxes/cylinders clutter the far, out-of-range part.
name: out_of_range
bounds: [0.0, 0.0, 40.0, 8.0]
walls:
  - [10.0, 0.0, 10.0, 5.0]  # leaves a 3 m gap at the north
  - [18.0, 3.0, 18.0, 8.0]  # leaves a 3 m gap at the south
  - [26.0, 0.0, 26.0, 5.0]
  - [33.0, 3.0, 33.0, 8.0]
boxes:
  - [6.0, 6.0, 1.2, 1.2, 0.0]
  - [22.0, 2.0, 1.5, 1.0, 0.5]
  - [30.0, 6.0, 1.0, 1.5, 0.0]
  - [36.5, 2.0, 1.2, 0.8, 0.3]
cylinders:
  - [14.0, 2.0, 0.3]
  - [14.5, 6.0, 0.35]
  - [22.5, 6.0, 0.4]
  - [29.5, 2.5, 0.35]
  - [36.0, 6.2, 0.3]
start: [2.0, 4.0, 0.0]
goal: [38.0, 4.0]
network:
  access_point: [3.0, 4.0]
  range: 15.0
  bandwidth: 20.0e+6
  tx_power: 0.1
  path_loss_exponent: 3.0
  noise_power: 1.0e-10
temperature:
  ambient: 25.0
  optimal: 25.0
  zones:
    - {center: [35.0, 4.0], radius: 1.5, celsius: 42.0}
