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

    def cells_of(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``cell_of`` for whole columns of points, as flat indices ``ix * n + iy``."""
        h, last = self.arena_m / 2, self.n - 1
        ix = np.clip(np.floor_divide(x + h, self.cell_m), 0, last).astype(np.int64)
        iy = np.clip(np.floor_divide(y + h, self.cell_m), 0, last).astype(np.int64)
        return ix * self.n + iy

    def cells_near(self, x: float, y: float, tolerance_m: float) -> tuple[int, ...]:
        """The flat indices of the cells within ``tolerance_m`` of (x, y) along each axis (one
        cell, or two or four near a border): where a body may have stood to report it."""
        near = {
            ix * self.n + iy
            for ix, iy in (
                self.cell_of(x + dx, y + dy) for dx in (-tolerance_m, tolerance_m) for dy in (-tolerance_m, tolerance_m)
            )
        }
        return tuple(sorted(near))

    def inside(self, x: float, y: float, margin_m: float = 0.0) -> bool:
        """Whether (x, y) lies in the arena, or within ``margin_m`` past its edge."""
        h = self.arena_m / 2 + margin_m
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


def select_block(
    grid: VisitationGrid, side: int, rng: np.random.Generator, near_first: bool = False
) -> tuple[int, int]:
    """The centre cell of a block with the least visits, uniformly among ties (near_first:
    among the ties nearest the nest, then uniformly)."""
    sums = grid.block_sums(side)
    ties = np.argwhere(sums == sums.min())  # row-major order: deterministic before the draw
    half = min(side, grid.n) // 2
    if near_first and len(ties) > 1:
        # squared distance of the centre cell's middle to the nest, in half-cells: exact integers
        d2 = ((2 * (ties + half) + 1 - grid.n) ** 2).sum(axis=1)
        ties = ties[d2 == d2.min()]
    lx, ly = ties[int(rng.integers(len(ties)))]
    return int(lx) + half, int(ly) + half


def block_of(centre: tuple[int, int], side: int, n: int) -> tuple[tuple[int, int], ...]:
    """The cells of the side x side block around ``centre`` that lie inside the grid."""
    r = min(side, n) // 2
    cx, cy = centre
    return tuple(
        (ix, iy) for ix in range(cx - r, cx + r + 1) for iy in range(cy - r, cy + r + 1) if 0 <= ix < n and 0 <= iy < n
    )
