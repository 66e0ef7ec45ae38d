"""The bounded visit queue of GCFA (at most Q_max logged positions, oldest dropped) and
the log that fills it and uploads it."""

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


class VisitLog:
    """GCFA's robot-side log (a part its brain is built with): a position every
    ``log_interval_s`` of searching into the bounded queue, and the upload batch frozen
    from it, sent unchanged at every nest visit until the server acknowledges it."""

    def __init__(self, capacity: int, log_ticks: int):
        self.queue = VisitQueue(capacity)
        self.log_ticks = log_ticks
        self.pending: tuple[int, tuple] | None = None  # (trip, batch) until acknowledged
        self.searched_ticks = 0  # searching time not yet logged
        self.since = 0  # the tick searching time is counted from

    def __len__(self) -> int:
        return len(self.queue)

    def count_from(self, tick: int) -> None:
        """Searching (again) from ``tick``: the time before it is not searching time."""
        self.since = tick

    def searched(self, tick: int, x: float, y: float) -> None:
        """At a search gate: the time since the last is searching time; each full
        interval logs the position."""
        self.searched_ticks += tick - self.since
        self.since = tick
        while self.searched_ticks >= self.log_ticks:
            self.queue.append(x, y)
            self.searched_ticks -= self.log_ticks

    def upload(self, trip: int) -> tuple[int, tuple]:
        """The (trip, batch) this nest visit sends: the unacknowledged batch, or the
        queue frozen now under ``trip``."""
        if self.pending is None and len(self.queue):
            self.pending = (trip, self.queue.freeze())
        return self.pending if self.pending else (trip, ())

    def ack(self, reply) -> None:
        if reply is not None and reply.acked and self.pending and reply.trip == self.pending[0]:
            self.pending = None
