"""The emulated wireless link between the robot and the cloud (thesis eq. 2.4), with no ROS.

Channel capacity at distance d from the access point (thesis eq. 2.4)::

    r(d) = B * log2(1 + P * d**-alpha / (N * sigma**2))          bit/s

with bandwidth B (Hz), transmit power P (W), path-loss exponent alpha, N interferers and noise power
sigma^2 (W). Distances below ``min_distance`` are clamped to it, so the capacity stays finite at the
access point. Beyond the access point's range the link is down (capacity 0, every message dropped).

The defaults of :class:`LinkConfig` are chosen so the link matters at the scale of our worlds (a
720-beam LaserScan serializes to 2937 bytes, a 400 x 280 OccupancyGrid to 112099 bytes)::

    d (m)   capacity (Mbit/s)   latency of a 720-beam scan   latency of a 400x280 map
    0.5     23.4  (the clamp)   21.0 ms                      58.3 ms
    1       19.9                21.2 ms                      65.0 ms
    5       11.8                22.0 ms                      96.0 ms
    10       8.3                22.8 ms                      127.9 ms
    18       5.4                24.4 ms                      186.9 ms

(latency of an isolated message: transmission 8 * size / r(d) plus ``base_rtt``). A world's
``network`` section may give its own channel parameters (bandwidth, tx_power, path_loss_exponent,
interferers, noise_power): those that are given (not None) override the config's, so every world can
have its own access point; the shipped worlds give B = 20 MHz, alpha = 3, sigma^2 = 1e-10 W, which
is ~350 Mbit/s even at 18 m.

Messages: each direction ("up": robot -> cloud, "down": cloud -> robot) has one FIFO transmitter. A
message handed to it at ``t_send`` starts when the transmitter is free, is on the air for its
serialized size / capacity and arrives ``base_rtt`` later::

    start = max(t_send, busy_until);  busy_until = start + 8 * size / r(d);  arrival = busy_until + base_rtt

so latency = queueing + size / capacity + base_rtt (a message is delayed by its serialized size /
capacity plus a base round-trip time; base_rtt is added once, as a fixed one-way delay). The link's
state (capacity, loss) is evaluated at ``t_send`` at the robot's position then. Messages arrive in
the order they were sent or not at all. A message is dropped when

* the link is down (robot beyond the range): it never enters the transmitter;
* it would wait more than ``max_queue_delay`` for the transmitter (a full buffer): it never enters;
* it is lost on the air, with probability p(d) = loss_base + (loss_edge - loss_base) * (d / range)
  ** loss_exponent: it was transmitted (its air time still delays the messages behind it) but
  never arrives.

Fault injection (``extra_loss``, ``force_down``; :meth:`LinkModel.set_faults` changes them at run
time): with ``extra_loss`` = e a message is lost with 1 - (1 - p(d)) (1 - e) (an independent extra
loss); with ``force_down`` the link is down wherever the robot is.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from offload_nav.core.params import ConfigError, param, validate
from offload_nav.world.model import NetworkSpec

DIRECTIONS = ("up", "down")
CHANNEL_PARAMS = ("bandwidth", "tx_power", "path_loss_exponent", "interferers", "noise_power")
"""The LinkConfig fields a world's NetworkSpec may override."""


@dataclass
class LinkConfig:
    """Parameters of the robot <-> cloud link (the ``cloud_link`` node's ``~params``); see
    config/cloud_link.yaml. Channel parameters given in the world's ``network`` section win."""
    bandwidth: float = param(1.0e6, "Channel bandwidth B of eq. 2.4, Hz (a world's network.bandwidth wins)",
                             lo=0.0, lo_open=True, hi=1.0e12)
    tx_power: float = param(0.1, "Transmit power P of eq. 2.4, W (a world's network.tx_power wins)",
                            lo=0.0, lo_open=True, hi=1.0e3)
    path_loss_exponent: float = param(3.5, "Path-loss exponent alpha of eq. 2.4 (a world's "
                                           "network.path_loss_exponent wins)", lo=0.0, lo_open=True, hi=10.0)
    interferers: float = param(1.0, "Number of interferers N of eq. 2.4 (a world's network.interferers wins)",
                               lo=0.0, lo_open=True, hi=1.0e6)
    noise_power: float = param(1.0e-7, "Noise power sigma^2 of eq. 2.4, W (a world's network.noise_power wins)",
                               lo=0.0, lo_open=True, hi=1.0)
    min_distance: float = param(0.5, "Distances to the access point below this, m, count as this in eq. 2.4 "
                                     "(finite capacity at the access point)", lo=0.0, lo_open=True, hi=100.0)
    base_rtt: float = param(0.02, "Fixed delay added to every message after its transmission, s",
                            lo=0.0, hi=10.0)
    loss_base: float = param(0.0, "Message loss probability at the access point", lo=0.0, hi=1.0)
    loss_edge: float = param(0.3, "Message loss probability at the edge of the range (>= loss_base)",
                             lo=0.0, hi=1.0)
    loss_exponent: float = param(4.0, "Loss grows as (distance / range) ** loss_exponent", lo=0.0, lo_open=True,
                                 hi=100.0)
    max_queue_delay: float = param(2.0, "A message that would wait longer than this, s, for the transmitter "
                                        "is dropped (full buffer)", lo=0.0, hi=3600.0)
    force: str = param("auto", "Node only: auto follows the offload agent's scan_plan (or an older "
                       "client's offload_request); on / off force offloading",
                       choices=("auto", "on", "off"))
    world: str = param("dead_end.yaml", "Node only: world file (its network section: access point, range, "
                                        "channel); relative names are looked up in worlds/")
    state_rate: float = param(5.0, "Node only: link_state publication rate, Hz (sim time)", lo=0.0, lo_open=True,
                              hi=1000.0)
    delivery_rate: float = param(200.0, "Node only: how often, Hz (sim time), arrived messages are published",
                                 lo=1.0, hi=10000.0)
    seed: int = param(0, "Seed of the message-loss generator; -1 draws a fresh one", lo=-1)
    max_scan_rate: float = param(0.0, "Node only: at most this many scans per second (sim time) are offloaded; "
                                      "0 sends every scan", lo=0.0, hi=1000.0)
    warn_period: float = param(5.0, "Node only: seconds between repeated warnings about malformed input",
                               lo=0.1, hi=3600.0)
    extra_loss: float = param(0.0, "Fault injection: each message is also lost with this probability, "
                                   "independently of p(d); the node re-reads ~extra_loss every fault_poll_period",
                              lo=0.0, hi=1.0)
    force_down: bool = param(False, "Fault injection: the link is down wherever the robot is (every message "
                                    "dropped); the node re-reads ~force_down every fault_poll_period")
    fault_poll_period: float = param(1.0, "Node only: seconds (sim time) between re-reads of ~extra_loss and "
                                          "~force_down from the parameter server", lo=0.05, hi=3600.0)
    cloud_server: str = param("cloud_slam", "Node only: name of the cloud SLAM node (resolved in the node's "
                                            "namespace); the cloud is available while it subscribes to "
                                            "cloud/scan. Empty: any subscriber counts")
    cloud_map_interval: float = param(1.0, "Node only: a live cloud SLAM answers a scan stamped this long, s, "
                                           "after its last map with a new map (grid_slam's map_update_interval)",
                                      lo=0.0, hi=3600.0)
    cloud_timeout: float = param(10.0, "Node only: the cloud counts as unavailable when a scan delivered to it "
                                       "that should have been answered (see cloud_map_interval) got no map "
                                       "back for this long, s (sim time)", lo=0.1, hi=3600.0)
    cloud_retry: float = param(10.0, "Node only: an unresponsive cloud is given another chance (reported "
                                     "available again) after this long, s (sim time)", lo=0.1, hi=3600.0)

    def check(self, source: str = "LinkConfig") -> None:
        """Validates every field's range and the fields' consistency; ConfigError names the parameter."""
        validate(self, source)
        if self.loss_edge < self.loss_base:
            raise ConfigError(f"{source}: parameter 'loss_edge' = {self.loss_edge!r}: must be >= "
                              f"loss_base ({self.loss_base!r})")


def capacity_bps(distance: float, bandwidth: float, tx_power: float, path_loss_exponent: float,
                 interferers: float, noise_power: float, min_distance: float = 0.5) -> float:
    """Channel capacity of thesis eq. 2.4, bit/s, at ``distance`` m (clamped below to ``min_distance``).

    Knows nothing of the access point's range: :meth:`LinkModel.state_at` makes it 0 beyond it."""
    d = max(float(distance), min_distance)
    snr = tx_power * d ** (-path_loss_exponent) / (interferers * noise_power)
    return bandwidth * math.log2(1.0 + snr)


def loss_probability(distance: float, range_m: float, loss_base: float, loss_edge: float,
                     loss_exponent: float) -> float:
    """p(d) = loss_base + (loss_edge - loss_base) * (d / range) ** loss_exponent within the range, 1 beyond."""
    if distance > range_m:
        return 1.0
    return loss_base + (loss_edge - loss_base) * (max(distance, 0.0) / range_m) ** loss_exponent


@dataclass(frozen=True)
class Channel:
    """The channel parameters in effect: the config's, overridden by the world's NetworkSpec."""
    bandwidth: float
    tx_power: float
    path_loss_exponent: float
    interferers: float
    noise_power: float
    min_distance: float

    def capacity(self, distance: float) -> float:
        return capacity_bps(distance, self.bandwidth, self.tx_power, self.path_loss_exponent,
                            self.interferers, self.noise_power, self.min_distance)


def effective_channel(config: LinkConfig, network: NetworkSpec, source: str = "network") -> Channel:
    """The config's channel parameters with those the world's ``network`` section gives (non-None)
    in their place. Raises ConfigError for a world value eq. 2.4 cannot use (interferers = 0)."""
    values = {}
    for name in CHANNEL_PARAMS:
        given = getattr(network, name, None)
        values[name] = float(given) if given is not None else getattr(config, name)
        if not (math.isfinite(values[name]) and values[name] > 0.0):
            where = f"{source}: network.{name}" if given is not None else f"{source}: parameter '{name}'"
            raise ConfigError(f"{where} = {values[name]!r}: eq. 2.4 needs a finite value > 0"
                              + (" (N = 0 would make the capacity infinite)" if name == "interferers" else ""))
    return Channel(min_distance=config.min_distance, **values)


@dataclass(frozen=True)
class LinkStatus:
    """The link seen from one robot position."""
    up: bool                    # within the access point's range
    distance: float             # robot to access point, m
    distance_to_edge: float     # m left before the link drops (negative outside the range)
    capacity_bps: float         # eq. 2.4, bit/s; 0 when down
    loss_probability: float     # p(d); 1 when down


class LinkModel:
    """The link between a robot at (x, y) and the access point of ``network``: capacity, loss and one
    FIFO transmitter per direction. Times are in seconds on any monotonic clock (sim time)."""

    def __init__(self, config: LinkConfig, network: NetworkSpec, rng: Optional[np.random.Generator] = None,
                 source: str = "network"):
        config.check(type(config).__name__)
        if not (math.isfinite(network.range) and network.range > 0):
            raise ConfigError(f"{source}: network.range = {network.range!r}: must be > 0")
        self.config = config
        self.network = network
        self.channel = effective_channel(config, network, source)
        self.rng = rng if rng is not None else np.random.default_rng(None if config.seed < 0 else config.seed)
        self.extra_loss = config.extra_loss       # fault injection, changeable at run time (set_faults)
        self.forced_down = config.force_down
        self.reset()

    def set_faults(self, extra_loss: Optional[float] = None, force_down: Optional[bool] = None) -> None:
        """Fault injection at run time: an extra, independent loss probability and/or the link forced down
        (None keeps the current value). ValueError for a probability outside [0, 1]."""
        if extra_loss is not None:
            if not (isinstance(extra_loss, (int, float)) and 0.0 <= float(extra_loss) <= 1.0):
                raise ValueError(f"extra_loss must be a probability in [0, 1], got {extra_loss!r}")
            self.extra_loss = float(extra_loss)
        if force_down is not None:
            self.forced_down = bool(force_down)

    def reset(self) -> None:
        """Empties both transmitters and zeroes the counters (the random generator keeps its state)."""
        self.busy_until = {d: -math.inf for d in DIRECTIONS}
        self.bytes_carried = {d: 0 for d in DIRECTIONS}
        self.drops = {"down": 0, "loss": 0, "queue": 0}
        self.last_latency: Optional[float] = None
        self.last_latency_by_direction: dict[str, Optional[float]] = {d: None for d in DIRECTIONS}

    @property
    def messages_dropped(self) -> int:
        return sum(self.drops.values())

    def state_at(self, x: float, y: float) -> LinkStatus:
        d = self.network.distance(x, y)
        up = d <= self.network.range and not self.forced_down
        c = self.config
        p = loss_probability(d, self.network.range, c.loss_base, c.loss_edge, c.loss_exponent) if up else 1.0
        if self.extra_loss > 0.0:
            p = 1.0 - (1.0 - p) * (1.0 - self.extra_loss)
        return LinkStatus(up=up, distance=d, distance_to_edge=self.network.range - d,
                          capacity_bps=self.channel.capacity(d) if up else 0.0, loss_probability=p)

    def send(self, size_bytes: int, t_send: float, x: float, y: float, direction: str = "up") -> Optional[float]:
        """Hands a message of ``size_bytes`` to the ``direction`` transmitter at ``t_send`` with the
        robot at (x, y). Returns its arrival time, or None when it is dropped (see the module doc)."""
        if direction not in DIRECTIONS:
            raise ValueError(f"direction must be one of {DIRECTIONS}, got {direction!r}")
        if not (size_bytes >= 0 and math.isfinite(t_send)):
            raise ValueError(f"send: need size_bytes >= 0 and a finite t_send, got {size_bytes!r}, {t_send!r}")
        state = self.state_at(x, y)
        if not state.up:
            self.drops["down"] += 1
            return None
        start = max(t_send, self.busy_until[direction])
        if start - t_send > self.config.max_queue_delay:
            self.drops["queue"] += 1
            return None
        self.busy_until[direction] = start + 8.0 * size_bytes / state.capacity_bps
        if self.rng.random() < state.loss_probability:
            self.drops["loss"] += 1
            return None
        arrival = self.busy_until[direction] + self.config.base_rtt
        self.bytes_carried[direction] += int(size_bytes)
        self.last_latency = self.last_latency_by_direction[direction] = arrival - t_send
        return arrival

    def queue_delay(self, t: float, direction: str = "up") -> float:
        """How long a message handed over at ``t`` would wait for the ``direction`` transmitter, s."""
        return max(0.0, self.busy_until[direction] - t)


class Throttle:
    """Lets at most ``rate`` events per second through (0: all); times in seconds."""

    def __init__(self, rate: float):
        self.period = 1.0 / rate if rate > 0 else 0.0
        self.last: Optional[float] = None

    def allow(self, t: float) -> bool:
        if self.period > 0 and self.last is not None and t - self.last < self.period - 1e-9 \
                and t >= self.last:
            return False
        self.last = t
        return True

    def reset(self) -> None:
        self.last = None
