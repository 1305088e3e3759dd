"""Is the cloud SLAM server there and answering? Bookkeeping behind ``LinkState.cloud_available``.

ROS-free: the cloud_link node feeds it what it sees (whether the server is connected, the scans it
delivered to the cloud, the maps that came back) on sim time, and asks for the status. The rule:

- not connected: unavailable;
- a scan delivered stamped ``map_interval`` or more after the newest cloud map calls for a new map;
  if none comes within ``timeout`` the cloud is unresponsive: unavailable for ``retry`` seconds,
  then given another chance (available until the next unanswered scan times out);
- any map from the cloud clears all of that.
"""
from __future__ import annotations

from typing import Optional


class CloudWatch:
    def __init__(self, map_interval: float, timeout: float, retry: float):
        if not (map_interval >= 0.0 and timeout > 0.0 and retry > 0.0):
            raise ValueError(f"CloudWatch: map_interval {map_interval!r} must be >= 0, timeout {timeout!r} "
                             f"and retry {retry!r} > 0 (seconds)")
        self.map_interval, self.timeout, self.retry = float(map_interval), float(timeout), float(retry)
        self.reset()

    def reset(self) -> None:
        """Forgets everything: a new episode, or sim time moved backwards."""
        self.awaiting_since: Optional[float] = None     # time a scan that calls for a new map reached the cloud
        self.map_stamp: Optional[float] = None          # stamp of the newest map from the cloud
        self.unresponsive_since: Optional[float] = None  # time the cloud was declared unresponsive

    def scan_delivered(self, stamp: float, now: float) -> None:
        """A scan stamped ``stamp`` reached the cloud at ``now``."""
        if self.awaiting_since is None and (self.map_stamp is None or stamp >= self.map_stamp + self.map_interval):
            self.awaiting_since = now       # a live cloud SLAM answers this scan with a map

    def map_received(self, stamp: float) -> None:
        """The cloud published a map stamped ``stamp``: it answers."""
        self.awaiting_since = self.unresponsive_since = None
        self.map_stamp = stamp

    def status(self, connected: bool, now: float, server: str = "the cloud SLAM server",
               topic: str = "cloud/scan") -> tuple[bool, str]:
        """(available, why not) at ``now``; ``connected``: ``server`` subscribes to ``topic``, the scans sent up."""
        if not connected:
            self.awaiting_since = self.unresponsive_since = None
            return False, f"{server} does not subscribe to {topic}"
        silent = f"no map from the cloud for {self.timeout:g} s after scans reached it"
        if self.unresponsive_since is not None:
            if now - self.unresponsive_since < self.retry:
                return False, silent
            self.unresponsive_since = self.awaiting_since = None     # give it another chance
        if self.awaiting_since is not None and now - self.awaiting_since > self.timeout:
            self.unresponsive_since, self.awaiting_since = now, None
            return False, silent
        return True, ""
