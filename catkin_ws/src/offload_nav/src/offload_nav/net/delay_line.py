"""An ordered queue of items waiting for their arrival time (the messages in flight on a link)."""
from __future__ import annotations

import heapq
import itertools
import math
from typing import Any


class DelayLine:
    """Items pushed with an arrival time come out of :meth:`pop_due` once that time has come, in
    arrival order (items with equal arrival times in the order they were pushed)."""

    def __init__(self):
        self._heap: list[tuple[float, int, Any]] = []
        self._seq = itertools.count()

    def push(self, arrival: float, item: Any) -> None:
        if not math.isfinite(arrival):
            raise ValueError(f"DelayLine.push: arrival time must be finite, got {arrival!r}")
        heapq.heappush(self._heap, (float(arrival), next(self._seq), item))

    def pop_due(self, now: float) -> list:
        """Removes and returns every item whose arrival time is <= ``now``, earliest first."""
        due = []
        while self._heap and self._heap[0][0] <= now:
            due.append(heapq.heappop(self._heap)[2])
        return due

    def next_arrival(self) -> float | None:
        """Arrival time of the earliest item still waiting (None when empty)."""
        return self._heap[0][0] if self._heap else None

    def clear(self) -> None:
        self._heap.clear()

    def __len__(self) -> int:
        return len(self._heap)
