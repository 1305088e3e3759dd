# cloud_link node ~params: the robot <-> cloud wireless link (thesis eq. 2.4); the world's network section gives the access point, range and may override the channel
# Defaults of offload_nav.network.LinkConfig; a test checks that this file and the dataclass agree.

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
# Node only: auto follows the offload_request topic; on / off force offloading [one of auto, on, off]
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
