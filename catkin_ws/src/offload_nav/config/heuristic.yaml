# The thesis' heuristic offloading policy (also the DQN warm start)
# Defaults of offload_nav.offload.baselines.HeuristicConfig; a test checks that this file and the dataclass agree.

# Offload when cloud_staleness (normalised) reaches this [>= 0.0; <= 1.0]
staleness_threshold: 0.33
# Never offload when s6 (distance to the network edge / range) is below this [>= -1.0; <= 1.0]
min_edge_fraction: 0.15
# The action it offloads with (1: the cloud; with several ranges, the index of the one it queries) [>= 1; <= 1000]
cloud_action: 1
