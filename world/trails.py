"""Where each body has been, at the visitation grid's resolution: for every robot, the
last tick its body stood in each grid cell.

The server refuses an upload whose positions are not places the robot's body passed
since its last acknowledged upload; this is the world's side of that check. It holds
O(robots x cells) integers whatever the run's length, and costs one vectorised cell
lookup a tick (a Python step only for the bodies that changed cell).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from central_server.grid import VisitationGrid

NEVER_PASSED = -1


class Trails:
    def __init__(self, grid: VisitationGrid, z: np.ndarray):
        self.grid = grid
        self.cell = grid.cells_of(z.real, z.imag)  # each body's cell now
        self.left: list[dict[int, int]] = [{} for _ in range(len(z))]  # cell -> last tick in it

    def update(self, tick: int, z: np.ndarray) -> None:
        """The bodies' cells after ``tick``'s step."""
        cells = self.grid.cells_of(z.real, z.imag)
        moved = np.flatnonzero(cells != self.cell)
        if len(moved):
            for i in moved.tolist():
                self.left[i][int(self.cell[i])] = tick - 1  # its last tick in the cell it left
            self.cell = cells

    def last_in(self, rid: int, tick: int, cells: Iterable[int]) -> list[int]:
        """For each cell, the last tick up to ``tick`` (now) robot ``rid``'s body stood in it."""
        here, left = int(self.cell[rid]), self.left[rid]
        return [tick if c == here else left.get(c, NEVER_PASSED) for c in cells]

    def forget(self, rid: int) -> None:
        """A rebooted brain: the places its body passed before count for no upload of the new
        boot (which remembers none of them)."""
        self.left[rid].clear()
