"""Resources that come back (``world.respawn``), so that a trial can run for a fixed time
and be measured as a rate.

The world keeps ``resources`` slots; a delivered resource's slot is free until it comes
back: ``in_place`` at the place it was first laid, ``random`` at a free place drawn by
the random distribution's rule, each ``respawn_delay_s`` after its delivery;
``distribution``: a cluster of the scenario's distribution (a resource of ``random``'s)
comes back whole, ``respawn_delay_s`` after its last resource's delivery, at a free
place drawn by the rule that laid it; or, with ``poisson``, a delivered resource is
gone and new ones arrive at exponential gaps of mean 60 / ``arrivals_per_min`` s, each
taking a free slot (an arrival that finds none is counted and dropped: at most
``resources`` are out at once). Every place is drawn
from the trial's respawn stream (protocol.seeds.respawn_rng), so the other streams draw
what they drew without it.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from protocol.scenario import Scenario
from protocol.seeds import respawn_rng
from world import distributions

PLACE_TRIES = 1000  # draws for a free place a tick; none found: tried again next tick


class Respawn:
    def __init__(self, scenario: Scenario, half: float, free=None):
        w, dt = scenario.params.world, scenario.params.world.tick_s
        self.mode = w.respawn
        self.half, self.free = half, free
        self.delay = round(w.respawn_delay_s / dt)
        self.rng = respawn_rng(scenario)
        self.due: deque[tuple[int, int]] = deque()  # (tick, slot) in the order they come due
        self.slots: deque[int] = deque()  # poisson: free slots, in the order they were freed
        self.dt = dt
        self.gap_s = 60.0 / w.arrivals_per_min if w.arrivals_per_min > 0 else float("inf")
        self.next_s = self._gap() if self.mode == "poisson" else float("inf")
        self.came_back = 0  # resources back in the arena (respawned or arrived)
        self.dropped = 0  # poisson arrivals that found no free slot
        if self.mode == "distribution":  # each slot's cluster, the clusters' slots and shapes
            shapes, sizes = distributions.clusters(scenario.distribution, scenario.resources)
            self.shapes = shapes
            self.members = np.split(np.arange(scenario.resources), np.cumsum(sizes)[:-1])
            self.cluster_of = np.repeat(np.arange(len(sizes)), sizes)
            self.left = np.array(sizes)  # of each cluster: its resources not delivered yet
            self.waiting = 0  # delivered resources whose cluster is not back yet

    def _gap(self) -> float:
        return float(self.rng.exponential(self.gap_s)) if self.gap_s != float("inf") else float("inf")

    def delivered(self, tick: int, slot: int) -> None:
        if self.mode == "poisson":
            self.slots.append(slot)
        elif self.mode == "distribution":
            c = int(self.cluster_of[slot])
            self.left[c] -= 1
            self.waiting += 1
            if self.left[c] == 0:
                self.due.append((tick + self.delay, c))
        else:
            self.due.append((tick + self.delay, slot))

    def back(self, tick: int, layout: np.ndarray, out: np.ndarray) -> list[tuple[int, complex]]:
        """The (slot, place) of each resource back in the arena at ``tick``; ``layout``
        holds each slot's first place, ``out`` the places of those in the arena now."""
        if self.mode == "poisson":
            return self._arrivals(tick, out)
        if self.mode == "distribution":
            return self._clusters(tick, out)
        back = []
        while self.due and self.due[0][0] <= tick:
            slot = self.due[0][1]
            place = complex(layout[slot]) if self.mode == "in_place" else self._place(out, back)
            if place is None:
                break  # no free place this tick: it and those after it wait for the next
            self.due.popleft()
            back.append((slot, place))
        self.came_back += len(back)
        return back

    def _arrivals(self, tick: int, out: np.ndarray) -> list[tuple[int, complex]]:
        back = []
        while self.next_s <= tick * self.dt:
            if not self.slots:
                self.dropped += 1
            else:
                place = self._place(out, back)
                if place is None:
                    break  # tried again next tick
                back.append((self.slots.popleft(), place))
            self.next_s += self._gap()
        self.came_back += len(back)
        return back

    def _clusters(self, tick: int, out: np.ndarray) -> list[tuple[int, complex]]:
        back: list[tuple[int, complex]] = []
        while self.due and self.due[0][0] <= tick:
            c = self.due[0][1]
            slots = self.members[c]
            pts = distributions.place_cluster(
                self.shapes[c][0], len(slots), self.half, self.rng, _taken(out, back), self.free, PLACE_TRIES
            )
            if pts is None:
                break  # no free place this tick: it and those after it wait for the next
            self.due.popleft()
            self.left[c] = len(slots)
            back += [(int(k), complex(x, y)) for k, (x, y) in zip(slots, pts, strict=True)]
        self.came_back += len(back)
        self.waiting -= len(back)
        return back

    def _place(self, out: np.ndarray, back) -> complex | None:
        p = distributions.place_one(self.half, self.rng, _taken(out, back), self.free, PLACE_TRIES)
        return None if p is None else complex(p[0], p[1])

    def pending(self) -> int:
        """Delivered resources not back yet (their slots)."""
        return self.waiting if self.mode == "distribution" else len(self.due) + len(self.slots)


def _taken(out: np.ndarray, back: list[tuple[int, complex]]) -> np.ndarray:
    """The places a new one must keep clear of, an (m, 2) array: those out, and those
    already back this tick."""
    placed = np.concatenate([out, np.array([p for _, p in back], dtype=complex)])
    return np.stack([placed.real, placed.imag], axis=1)
