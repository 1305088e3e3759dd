# Graph-test world: a wall 3 m ahead of the start (its near face at x = 2.95), a post on the left.
name: wall_ahead
bounds: [-3.0, -3.0, 6.0, 3.0]
walls: [[3.0, -2.5, 3.0, 2.5]]
cylinders: [[0.0, 2.0, 0.3]]
start: [0.0, 0.0, 0.0]
goal: [2.0, 0.0]
network: {access_point: [0.0, 0.0], range: 15.0}
temperature: {ambient: 20.0, optimal: 25.0, zones: [{center: [1.0, 0.0], radius: 20.0, celsius: 31.5}]}
