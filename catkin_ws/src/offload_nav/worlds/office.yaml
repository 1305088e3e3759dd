# office: a 20 x 14 m floor with a 2 m wide east-west hallway (y 6..8) and four rooms, two on each
# side, reached through 1.5 m doors. The start is in the south-west room, the goal in the north-east
# room. With a 1.2 m laser the robot sees a door only when it is next to it; an offloaded 12 m scan
# sees through the doors down the hallway, so the route through the right doors is found early.
# The access point is in the hallway (range 15 m); the south-east room is a warm server room.
name: office
bounds: [0.0, 0.0, 20.0, 14.0]
walls:
  # hallway north side, doors at x 3.0..4.5 (north-west room) and x 15.0..16.5 (north-east room)
  - [0.0, 8.0, 3.0, 8.0]
  - [4.5, 8.0, 15.0, 8.0]
  - [16.5, 8.0, 20.0, 8.0]
  # hallway south side, doors at x 6.0..7.5 (south-west room) and x 12.0..13.5 (south-east room)
  - [0.0, 6.0, 6.0, 6.0]
  - [7.5, 6.0, 12.0, 6.0]
  - [13.5, 6.0, 20.0, 6.0]
  # walls between the rooms
  - [10.0, 8.0, 10.0, 14.0]
  - [10.0, 0.0, 10.0, 6.0]
boxes:                      # desks, shelves and a server rack
  - [2.5, 4.3, 1.6, 0.8, 0.0]
  - [7.5, 1.0, 2.0, 0.6, 0.0]
  - [2.0, 12.8, 1.6, 0.8, 0.0]
  - [7.0, 11.0, 1.2, 1.2, 0.0]
  - [16.5, 12.6, 1.6, 0.8, 0.0]
  - [12.0, 11.0, 0.6, 2.0, 0.0]
  - [17.0, 2.0, 0.8, 2.5, 0.0]
cylinders:                  # plants
  - [9.4, 13.4, 0.25]
  - [0.6, 0.6, 0.25]
  - [19.3, 9.0, 0.3]
start: [2.5, 2.5, 0.0]
goal: [17.5, 10.5]
network:
  access_point: [10.0, 7.5]
  range: 15.0
  bandwidth: 20.0e+6
  tx_power: 0.1
  path_loss_exponent: 3.3   # walls attenuate
  noise_power: 1.0e-10
temperature:
  ambient: 23.0
  optimal: 25.0
  zones:
    - {center: [16.0, 2.5], radius: 2.5, celsius: 40.0}
