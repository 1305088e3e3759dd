# cloud_link node ~params: the robot <-> cloud wireless link (thesis eq. 2.4); the world's network section gives the access point, range and may override the channel
# Defaults of offload_nav.net.link_model.LinkConfig; a test checks that this file and the dataclass agree.

# Channel bandwidth B of eq. 2.4, Hz (a world's network.bandwidth wins) [> 0.0; <= 1000000000000.0]
bandwidth: 1000000.0
# Transmit power P of eq. 2.4, W (a world's network.tx_power wins) [> 0.0; <= 1000.0]
tx_power: 0.1
# Path-loss exponent alpha of eq. 2.4 (a world's network.path_loss_exponent wins) [> 0.0; <= 10.0]
path_loss_exponent: 3.5
# Number of interferers N of eq. 2.4 (a world's network.interferers wins) [> 0.0; <= 1000000.0]
interferers: 1.0
# Noise power sigma^2 of eq. 2.4, W (a world's network.noise_power wins) [> 0.0; <= 1.0]
noise_power: 1.0e-07
# Distances to the access point below this, m, count as this in eq. 2.4 (finite capacity at the access point) [> 0.0; <= 100.0]
min_distance: 0.5
# Fixed delay added to every message after its transmission, s [>= 0.0; <= 10.0]
base_rtt: 0.02
# Message loss probability at the access point [>= 0.0; <= 1.0]
loss_base: 0.0
# Message loss probability at the edge of the range (>= loss_base) [>= 0.0; <= 1.0]
loss_edge: 0.3
# Loss grows as (distance / range) ** loss_exponent [> 0.0; <= 100.0]
loss_exponent: 4.0
# A message that would wait longer than this, s, for the transmitter is dropped (full buffer) [>= 0.0; <= 3600.0]
max_queue_delay: 2.0
# Node only: auto follows the offload agent's scan_plan (or an older client's offload_request); on / off force offloading [one of auto, on, off]
force: auto
# Node only: world file (its network section: access point, range, channel); relative names are looked up in worlds/
world: dead_end.yaml
# Node only: link_state publication rate, Hz (sim time) [> 0.0; <= 1000.0]
state_rate: 5.0
# Node only: how often, Hz (sim time), arrived messages are published [>= 1.0; <= 10000.0]
delivery_rate: 200.0
# Seed of the message-loss generator; -1 draws a fresh one [>= -1]
seed: 0
# Node only: at most this many scans per second (sim time) are offloaded; 0 sends every scan [>= 0.0; <= 1000.0]
max_scan_rate: 0.0
# Node only: seconds between repeated warnings about malformed input [>= 0.1; <= 3600.0]
warn_period: 5.0
# Fault injection: each message is also lost with this probability, independently of p(d); the node re-reads ~extra_loss every fault_poll_period [>= 0.0; <= 1.0]
extra_loss: 0.0
# Fault injection: the link is down wherever the robot is (every message dropped); the node re-reads ~force_down every fault_poll_period
force_down: false
# Node only: seconds (sim time) between re-reads of ~extra_loss and ~force_down from the parameter server [>= 0.05; <= 3600.0]
fault_poll_period: 1.0
# Node only: name of the cloud SLAM node (resolved in the node's namespace); the cloud is available while it subscribes to cloud/scan. Empty: any subscriber counts
cloud_server: cloud_slam
# Node only: a live cloud SLAM answers a scan stamped this long, s, after its last map with a new map (grid_slam's map_update_interval) [>= 0.0; <= 3600.0]
cloud_map_interval: 1.0
# Node only: the cloud counts as unavailable when a scan delivered to it that should have been answered (see cloud_map_interval) got no map back for this long, s (sim time) [>= 0.1; <= 3600.0]
cloud_timeout: 10.0
# Node only: an unresponsive cloud is given another chance (reported available again) after this long, s (sim time) [>= 0.1; <= 3600.0]
cloud_retry: 10.0
