# Occupancy features of the fused map for the offloading state and reward (published by map_fusion).
Header header                 # stamp: sim time of the fused map; frame_id: map
float64 known_fraction_near   # fraction of known cells within `radius` of the robot, 0..1
float64 information_gain      # cells newly known since the previous fused map, as m^2
uint32 newly_known_cells      # the same, in cells
float64 cloud_map_age         # s since the stamp of the last cloud map merged (inf: none yet)
float64 radius                # m, the neighbourhood of known_fraction_near
