"""The robot <-> cloud link's behaviour, with no ROS: what is sent, when it arrives, what is forwarded.

One object for the two places the link exists: the training env (:class:`offload_nav.offload.env.OffloadNavEnv`)
and the ``cloud_link`` node (:mod:`offload_nav.nodes.cloud_link_node`), so a policy is trained on the
link it runs on. It composes

- :class:`offload_nav.net.link_model.LinkModel`: capacity, loss and one FIFO transmitter per direction;
- a :class:`offload_nav.net.delay_line.DelayLine` per direction: the messages in flight;
- a :class:`offload_nav.net.link_model.Throttle`: at most ``max_scan_rate`` scans a second go up;
- :class:`offload_nav.net.cloud_watch.CloudWatch`: is the cloud SLAM server there and answering?

and holds the forwarding rules:

- a scan goes up only while offloading (and the throttle lets it);
- while offloading every map from the cloud goes down; after offloading stopped, the map that answers
  the last scans delivered (stamped at or after the newest of them) still does: a query gets its result;
- when offloading starts, the newest map the cloud sent is sent down again (the robot starts listening:
  ROS gives a late subscriber the latched map).

Messages are opaque items with a size in bytes and a header stamp (s); times are sim seconds. The robot's
position (for the link's physics) is given with every send.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from offload_nav.net.cloud_watch import CloudWatch
from offload_nav.net.delay_line import DelayLine
from offload_nav.net.link_model import LinkConfig, LinkModel, LinkStatus, Throttle
from offload_nav.world.model import NetworkSpec


@dataclass(frozen=True)
class Message:
    """A message on the link: its payload, serialized size and header stamp."""
    item: Any
    size: int
    stamp: float


def episode_link_rng(episode_seed: int) -> np.random.Generator:
    """The message-loss generator of the episode seeded ``episode_seed``: the training env's, and the
    ROS graph's when its ``cloud_link`` is reset with that seed (``~reset``, ResetLink)."""
    return np.random.default_rng(int(episode_seed) + 1)


class CloudLink:
    """See the module docstring. ``offloading`` is the initial state (the node's ``~force on``)."""

    def __init__(self, config: LinkConfig, network: NetworkSpec, rng: Optional[np.random.Generator] = None,
                 source: str = "network", offloading: bool = False):
        self.config = config
        self.model = LinkModel(config, network, rng=rng, source=source)
        self.up_line, self.down_line = DelayLine(), DelayLine()
        self.scan_throttle = Throttle(config.max_scan_rate)
        self.watch = CloudWatch(config.cloud_map_interval, config.cloud_timeout, config.cloud_retry)
        self.offloading = bool(offloading)
        self.latest_map: Optional[Message] = None
        self.unanswered_stamp: Optional[float] = None   # newest scan delivered to the cloud not yet answered

    # --- the robot side ----------------------------------------------------------------------
    def set_offloading(self, on: bool, now: float, x: float, y: float) -> bool:
        """Starts or stops offloading at ``now`` with the robot at (x, y); True if the state changed."""
        on = bool(on)
        if on == self.offloading:
            return False
        self.offloading = on
        if on:
            self.scan_throttle.reset()
            if self.latest_map is not None:
                self._send_down(self.latest_map, now, x, y)
        return True

    def send_scan(self, item: Any, size: int, stamp: float, now: float, x: float, y: float) -> Optional[float]:
        """A scan offered at ``now``: its arrival time at the cloud, or None (not offloading, throttled,
        dropped by the link)."""
        if not self.offloading or not self.scan_throttle.allow(now):
            return None
        arrival = self.model.send(size, now, x, y, "up")
        if arrival is not None:
            self.up_line.push(arrival, Message(item, int(size), float(stamp)))
        return arrival

    # --- the cloud side ----------------------------------------------------------------------
    def map_from_cloud(self, item: Any, size: int, stamp: float, now: float, x: float, y: float) -> Optional[float]:
        """The cloud SLAM published a map stamped ``stamp`` at ``now``: its arrival time at the robot,
        or None (not forwarded, or dropped by the link)."""
        msg = Message(item, int(size), float(stamp))
        self.latest_map = msg
        self.watch.map_received(msg.stamp)
        answers = self.unanswered_stamp is not None and msg.stamp >= self.unanswered_stamp
        if not (self.offloading or answers):
            return None
        self.unanswered_stamp = None
        return self._send_down(msg, now, x, y)

    def _send_down(self, msg: Message, now: float, x: float, y: float) -> Optional[float]:
        arrival = self.model.send(msg.size, now, x, y, "down")
        if arrival is not None:
            self.down_line.push(arrival, msg)
        return arrival

    # --- time ----------------------------------------------------------------------------------
    def deliver(self, now: float) -> tuple[list[Message], list[Message]]:
        """The messages that arrived by ``now``: (scans at the cloud, maps at the robot), earliest first."""
        scans, maps = self.up_line.pop_due(now), self.down_line.pop_due(now)
        if scans:
            self.unanswered_stamp = scans[-1].stamp
            self.watch.scan_delivered(scans[-1].stamp, now)
        return scans, maps

    def next_arrival(self) -> Optional[float]:
        """When the next message in flight arrives (None: nothing in flight)."""
        times = [t for t in (self.up_line.next_arrival(), self.down_line.next_arrival()) if t is not None]
        return min(times) if times else None

    def cloud_status(self, connected: bool, now: float, server: str = "the cloud SLAM server",
                     topic: str = "cloud/scan") -> tuple[bool, str]:
        """(available, why not): see :class:`CloudWatch`; ``connected``: the server subscribes to the scans."""
        return self.watch.status(connected, now, server, topic)

    def state_at(self, x: float, y: float) -> LinkStatus:
        return self.model.state_at(x, y)

    def reset(self, forget_map: bool = True, rng: Optional[np.random.Generator] = None) -> None:
        """Drops the messages in flight, zeroes the counters and the cloud's answer tracking; a new
        episode also forgets the cloud's newest map (``forget_map``), and draws its losses from ``rng``
        when given (:func:`episode_link_rng`)."""
        self.model.reset()
        if rng is not None:
            self.model.rng = rng
        self.up_line.clear()
        self.down_line.clear()
        self.scan_throttle.reset()
        self.watch.reset()
        self.unanswered_stamp = None
        if forget_map:
            self.latest_map = None
