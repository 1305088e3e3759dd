# cylinders: a cluttered 16 x 16 m field of 40 cylinders (radius 0.15..0.4 m, a jittered 2.4 m grid
# plus a few in between; positions fixed here, not random at load). The straight diagonal from the
# start (south-west corner) to the goal (north-east corner) is blocked, so the robot has to weave.
# With a 1.2 m laser it only sees the next one or two cylinders and tends to wander into pockets;
# an offloaded 12 m scan sees the gaps far ahead. At least one route keeps >= 1.2 m gaps.
# The access point is in the middle (range 15 m); one corner of the field is hot.
name: cylinders
bounds: [0.0, 0.0, 16.0, 16.0]
cylinders:                  # [cx, cy, radius]
  - [ 1.89,  6.45, 0.35]
  - [ 1.77,  8.87, 0.30]
  - [ 1.66, 11.27, 0.30]
  - [ 1.65, 14.05, 0.20]
  - [ 4.50,  2.07, 0.15]
  - [ 4.46,  4.32, 0.20]
  - [ 4.04,  7.09, 0.25]
  - [ 4.34,  9.23, 0.35]
  - [ 4.25, 11.85, 0.20]
  - [ 4.08, 14.06, 0.20]
  - [ 6.70,  2.04, 0.15]
  - [ 6.85,  4.50, 0.30]
  - [ 6.94,  6.74, 0.25]
  - [ 6.77,  9.54, 0.25]
  - [ 6.64, 11.84, 0.40]
  - [ 7.02, 13.67, 0.25]
  - [ 9.22,  2.30, 0.40]
  - [ 9.16,  4.49, 0.15]
  - [ 8.89,  6.73, 0.25]
  - [ 8.92,  9.19, 0.15]
  - [ 9.57, 11.26, 0.35]
  - [ 9.26, 14.30, 0.25]
  - [11.47,  1.88, 0.30]
  - [11.66,  4.36, 0.15]
  - [11.96,  6.78, 0.40]
  - [11.25,  9.38, 0.25]
  - [11.72, 11.99, 0.30]
  - [11.43, 13.91, 0.40]
  - [13.88,  2.35, 0.25]
  - [13.73,  4.09, 0.15]
  - [13.77,  6.63, 0.40]
  - [13.80,  9.11, 0.30]
  - [13.66, 11.56, 0.35]
  - [13.82, 13.71, 0.30]
  - [ 3.35,  7.91, 0.20]
  - [ 5.57,  5.54, 0.20]
  - [ 7.86,  3.07, 0.20]
  - [ 7.89,  7.89, 0.20]
  - [10.39,  5.64, 0.20]
start: [1.0, 1.0, 0.785]
goal: [15.0, 15.0]
network:
  access_point: [8.0, 8.0]
  range: 15.0
  bandwidth: 20.0e+6
  tx_power: 0.1
  path_loss_exponent: 3.0
  noise_power: 1.0e-10
temperature:
  ambient: 25.0
  optimal: 25.0
  zones:
    - {center: [14.0, 2.0], radius: 2.0, celsius: 45.0}
