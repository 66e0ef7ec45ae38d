"""Where each body has been, at the visitation grid's resolution: for every robot, the
last tick its body stood in each grid cell.

The server refuses an upload whose positions are not places the robot's body passed
since its last served request; this is the world's side of that check. It holds
O(robots x cells) integers whatever the run's length. The bodies' positions are kept
for a block of ticks and their cells found for the whole block at once (a tick costs
one array copy, not a dozen numpy calls); a question first takes in the ticks kept so
far, so every answer is exact to the tick. A lock makes a question from another thread
(the world node answers the server's while it steps) safe.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable

import numpy as np

from protocol.geometry import GridGeometry

NEVER_PASSED = -1
BLOCK_TICKS = 64


class Trails:
    def __init__(self, grid: GridGeometry, z: np.ndarray, tick: int = 0):
        self.grid = grid
        self.cell = grid.cells_of(z.real, z.imag)  # each body's cell at ``tick``
        self.tick = tick  # the last tick taken in
        self.left: list[dict[int, int]] = [{} for _ in range(len(z))]  # cell -> last tick in it
        self.kept = np.empty((BLOCK_TICKS, len(z)), dtype=complex)  # positions not taken in yet
        self.count = 0
        self.lock = threading.Lock()

    def update(self, tick: int, z: np.ndarray) -> None:
        """The bodies' positions after ``tick``'s step (ticks come one after another)."""
        with self.lock:
            self.kept[self.count] = z
            self.count += 1
            if self.count == BLOCK_TICKS:
                self._take_in()

    def _take_in(self) -> None:
        """Each body's cell at every kept tick; where it changed, the cell left and when."""
        k = self.count
        if not k:
            return
        zs = self.kept[:k]
        cells = self.grid.cells_of(zs.real, zs.imag)  # (k ticks, robots)
        before = np.vstack([self.cell[None, :], cells[:-1]])
        first = self.tick + 1
        for t, i in zip(*(a.tolist() for a in np.nonzero(cells != before))):
            self.left[i][int(before[t, i])] = first + t - 1  # its last tick in the cell it left
        self.cell = cells[-1].copy()
        self.tick += k
        self.count = 0

    def last_in(self, rid: int, cells: Iterable[int]) -> list[int]:
        """For each cell, the last tick robot ``rid``'s body stood in it (-1: never)."""
        with self.lock:
            self._take_in()
            here, left, now = int(self.cell[rid]), self.left[rid], self.tick
            return [now if c == here else left.get(c, NEVER_PASSED) for c in cells]

    def forget(self, rid: int) -> None:
        """A rebooted brain: the places its body passed before count for no upload of the new
        boot (which remembers none of them)."""
        with self.lock:
            self._take_in()
            self.left[rid].clear()
