"""The n x n visitation grid: counters only, never raw positions.

Uploaded visits and block reservations are counted apart, so the grid can be
audited (counts = acknowledged visits + reservations).
"""

from __future__ import annotations

import math

import numpy as np


class VisitationGrid:
    def __init__(self, arena_m: float, cell_m: float):
        self.arena_m = arena_m
        self.cell_m = cell_m
        self.n = math.ceil(arena_m / cell_m - 1e-9)
        self.visits = np.zeros((self.n, self.n), dtype=np.int64)  # [ix, iy]
        self.reservations = np.zeros((self.n, self.n), dtype=np.int64)

    @property
    def counts(self) -> np.ndarray:
        return self.visits + self.reservations

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """The cell holding (x, y); points on the far wall belong to the last cell."""
        h = self.arena_m / 2
        ix = min(max(int((x + h) // self.cell_m), 0), self.n - 1)
        iy = min(max(int((y + h) // self.cell_m), 0), self.n - 1)
        return ix, iy

    def inside(self, x: float, y: float) -> bool:
        h = self.arena_m / 2
        return -h <= x <= h and -h <= y <= h

    def add_visits(self, cells) -> None:
        for ix, iy in cells:
            self.visits[ix, iy] += 1

    def block_sums(self, side: int) -> np.ndarray:
        """Sum of counts of every side x side block inside the grid, indexed by its lower-left
        cell; O(n^2) with a summed-area table."""
        side = min(side, self.n)
        sat = np.zeros((self.n + 1, self.n + 1), dtype=np.int64)
        sat[1:, 1:] = self.counts.cumsum(0).cumsum(1)
        return sat[side:, side:] - sat[:-side, side:] - sat[side:, :-side] + sat[:-side, :-side]


def select_block(grid: VisitationGrid, side: int, rng: np.random.Generator) -> tuple[int, int]:
    """The centre cell of a block with the least visits, uniformly among ties."""
    sums = grid.block_sums(side)
    ties = np.argwhere(sums == sums.min())  # row-major order: deterministic before the draw
    lx, ly = ties[int(rng.integers(len(ties)))]
    half = min(side, grid.n) // 2
    return int(lx) + half, int(ly) + half
