"""Geometry every process shares: angles, and the arena's grid of cells.

The world counts which cells its bodies pass through (world.trails) and the server
counts the visits robots upload to the same cells (central_server.grid): both ask this
one ``GridGeometry`` where a point lies, so the two can never disagree on a cell.
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2 * math.pi


def wrap(a):
    """Wrap angles to [-pi, pi)."""
    return (a + math.pi) % TWO_PI - math.pi


class GridGeometry:
    """The n x n cells of side ``cell_m`` over an arena of side ``arena_m`` centred on
    the nest; cell (ix, iy) counts from the corner at (-side/2, -side/2)."""

    def __init__(self, arena_m: float, cell_m: float):
        self.arena_m = arena_m
        self.cell_m = cell_m
        self.n = math.ceil(arena_m / cell_m - 1e-9)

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
