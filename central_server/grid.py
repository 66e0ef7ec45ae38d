"""The n x n visitation grid: counters only, never raw positions.

Uploaded visits and block reservations are counted apart, so the grid can be
audited (counts = acknowledged visits + reservations).
"""

from __future__ import annotations

import numpy as np

from protocol.geometry import GridGeometry


class VisitationGrid(GridGeometry):
    """The shared cells (protocol.geometry), with the server's counters."""

    def __init__(self, arena_m: float, cell_m: float):
        super().__init__(arena_m, cell_m)
        self.visits = np.zeros((self.n, self.n), dtype=np.int64)  # [ix, iy]
        self.reservations = np.zeros((self.n, self.n), dtype=np.int64)

    @property
    def counts(self) -> np.ndarray:
        return self.visits + self.reservations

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
    grid: VisitationGrid, side: int, rng: np.random.Generator, near_first: bool = False, covered=None
) -> tuple[int, int]:
    """The centre cell of a block with the least visits, uniformly among ties (near_first:
    among the ties nearest the nest, then uniformly); never a block centred on a cell an
    obstacle covers (``covered``, an n x n bool array)."""
    sums = grid.block_sums(side)
    half = min(side, grid.n) // 2
    if covered is not None and covered.any():
        centres = covered[half : half + sums.shape[0], half : half + sums.shape[1]]
        sums = np.where(centres, np.iinfo(np.int64).max, sums)
    ties = np.argwhere(sums == sums.min())  # row-major order: deterministic before the draw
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
