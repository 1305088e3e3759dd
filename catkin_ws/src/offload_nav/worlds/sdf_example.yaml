# Sidecar of sdf_example.sdf: everything an SDF world lacks (no geometry here). The bounds are left
# out, so they are derived from the obstacles (their bounding box padded by 0.5 m); the name comes
# from <world name=...>. The access point covers the whole room.
start: [-3.0, 2.0, 0.0]
goal: [3.0, -2.0]
network:
  access_point: [0.0, 0.0]
  range: 10.0
  bandwidth: 20.0e+6
  tx_power: 0.1
  path_loss_exponent: 3.0
  noise_power: 1.0e-10
temperature:
  ambient: 24.0
  optimal: 25.0
  zones:
    - {center: [2.5, 2.0], radius: 0.8, celsius: 38.0}
