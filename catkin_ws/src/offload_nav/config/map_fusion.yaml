# map_fusion node ~params: the fused map /map and its MapFeatures
# Defaults of offload_nav.nav.fusion.FusionConfig; a test checks that this file and the dataclass agree.

# How often, Hz, the held cloud map's age is checked (an expired one leaves the fused map); input maps are fused as they arrive, as in the training env [> 0.0; <= 100.0]
rate: 2.0
# A cloud map whose header stamp is older than this, s, relative to now, is not merged [> 0.0; <= 1000000.0]
max_cloud_age: 30.0
# Radius, m, of the neighbourhood of known_fraction_near [> 0.0; <= 50.0]
feature_radius: 3.0
# Robot base frame (its position comes from tf map_frame -> base_frame)
base_frame: base_link
# Frame of both input maps and of the fused map
map_frame: map
# Seconds between repeated warnings (malformed maps, missing tf) [>= 0.1; <= 3600.0]
warn_period: 5.0
