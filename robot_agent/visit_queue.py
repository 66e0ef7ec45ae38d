"""The bounded visit queue of GCFA: at most Q_max logged positions, oldest dropped."""

from __future__ import annotations

from collections import deque


class VisitQueue:
    def __init__(self, capacity: int):
        self._items: deque[tuple[float, float]] = deque(maxlen=capacity)

    def append(self, x: float, y: float) -> None:
        self._items.append((round(x, 4), round(y, 4)))

    def freeze(self) -> tuple[tuple[float, float], ...]:
        """Hand over the logged positions as an upload batch and start afresh."""
        batch = tuple(self._items)
        self._items.clear()
        return batch

    def __len__(self) -> int:
        return len(self._items)

    @property
    def capacity(self) -> int:
        return self._items.maxlen or 0
