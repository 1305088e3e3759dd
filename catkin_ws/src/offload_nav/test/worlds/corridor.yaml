# Graph-test world: a 2 m wide, 12 m long corridor closed at its far end, the access point at the start.
name: corridor
bounds: [-2.0, -3.0, 14.0, 3.0]
walls:
  - [0.0, -1.0, 12.0, -1.0]
  - [0.0, 1.0, 12.0, 1.0]
  - [12.0, -1.0, 12.0, 1.0]
start: [1.0, 0.0, 0.0]
goal: [10.0, 0.0]
network: {access_point: [1.0, 0.0], range: 20.0}
