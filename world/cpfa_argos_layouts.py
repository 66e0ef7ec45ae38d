"""CPFA-ARGoS's resource generator's rules (``world.placement = "cpfa_argos"``), drawn from
our generator: the layouts of CPFA-ARGoS's example as it ships, for runs in that setup.

The rules, from CPFA-ARGoS (BCLab-UNM/CPFA-ARGoS 18fc0d9, CPFA/CPFA_loop_functions.cpp):
a resource has radius 0.05 m and a cluster is a lattice 3 radii apart (0.15 m), filled row
by row from its lower-left item (RandomFoodDistribution, lines 229-244;
ClusterFoodDistribution, 246-287; PowerLawFoodDistribution, 289-384). A position, or a
cluster's lower-left item, is drawn uniformly in the forage range until the cluster fits
(IsOutOfBounds, 386-419): its box, one radius beyond its items plus one lattice step
past the last column and row, lies a radius inside the forage range, and none of its
items comes within two radii of a resource already placed (IsCollidingWithFood, 428-437)
nor within the nest radius plus one of the nest centre (IsCollidingWithNest, 421-426).
A power-law cluster gives up after 201 redraws (lines 355-362) and stays where the last one fell. Power-law
levels: the smallest p >= 1 with 4^p + p 4^p >= N gives R = p + 1 levels, level h holding 4^h
square clusters of side 2^(R-1-h); every level is filled, row by row, until the running count
reaches s + h o, where o = N / R and s = o when R divides N, else o = N // R + 1 and
s = o - ((4^p + p 4^p - N) mod R) (lines 314-335). ``clustered`` is 4 clusters (the
example's count) of one cols x rows lattice holding N / 4.
"""

from __future__ import annotations

import numpy as np

from world.distributions import PlacementError

FOOD_RADIUS_M = 0.05
STEP_M = 3 * FOOD_RADIUS_M
CLUSTERS = 4
POWERLAW_REDRAWS = 200
MAX_TRIES = 100_000


class _Placer:
    def __init__(self, half: float, nest_radius_m: float, rng: np.random.Generator):
        self.half = half
        self.nest2 = (nest_radius_m + FOOD_RADIUS_M) ** 2
        self.rng = rng
        self.placed: list[tuple[float, float]] = []

    def draw(self) -> tuple[float, float]:
        x = float(self.rng.uniform(-self.half, self.half))
        y = float(self.rng.uniform(-self.half, self.half))
        return x, y

    def out_of_bounds(self, x: float, y: float, cols: int, rows: int) -> bool:
        r, lo, hi = FOOD_RADIUS_M, -self.half + FOOD_RADIUS_M, self.half - FOOD_RADIUS_M
        if x - r < lo or x + r + STEP_M * cols > hi or y - r < lo or y + r + STEP_M * rows > hi:
            return True
        near2 = (2 * FOOD_RADIUS_M) ** 2
        for j in range(rows):
            for k in range(cols):
                px, py = x + k * STEP_M, y + j * STEP_M
                if px * px + py * py < self.nest2:
                    return True
                if any((px - qx) ** 2 + (py - qy) ** 2 < near2 for qx, qy in self.placed):
                    return True
        return False

    def corner(self, cols: int, rows: int, redraws: int = MAX_TRIES, give_up: bool = False) -> tuple[float, float]:
        x, y = self.draw()
        drawn = 0
        while self.out_of_bounds(x, y, cols, rows):
            drawn += 1
            x, y = self.draw()
            if drawn > redraws:
                if give_up:
                    return x, y
                raise PlacementError(f"resources: could not place a {cols} x {rows} cluster in the arena")
        return x, y

    def fill(self, x: float, y: float, cols: int, count: int) -> None:
        for i in range(count):
            self.placed.append((x + (i % cols) * STEP_M, y + (i // cols) * STEP_M))

    def powerlaw(self, count: int) -> None:
        p, total = 0, 0
        while total < count:
            p += 1
            total = 4**p + p * 4**p
        levels = p + 1
        if count % levels == 0:
            single = other = count // levels
        else:
            other = count // levels + 1
            single = other - (total - count) % levels
        for h in range(levels):
            side, stop = 2 ** (levels - 1 - h), single + h * other
            for _ in range(4**h):
                if len(self.placed) == stop:
                    break
                x, y = self.corner(side, side, POWERLAW_REDRAWS, give_up=True)
                self.fill(x, y, side, min(side * side, stop - len(self.placed)))


def place(distribution: str, count: int, half: float, nest_radius_m: float, rng: np.random.Generator) -> np.ndarray:
    """``count`` positions (count x 2) by CPFA-ARGoS's rules inside the forage range
    [-half, half]^2."""
    placer = _Placer(half, nest_radius_m, rng)
    if distribution == "random":
        for _ in range(count):
            placer.fill(*placer.corner(1, 1), 1, 1)
    elif distribution == "clustered":
        cols, rows = cluster_shape(count)
        for _ in range(CLUSTERS):
            placer.fill(*placer.corner(cols, rows), cols, cols * rows)
    elif distribution == "powerlaw":
        placer.powerlaw(count)
    else:
        raise PlacementError(f"distribution: unknown {distribution!r}")
    if len(placer.placed) != count:
        raise PlacementError(f"resources: CPFA-ARGoS's power-law levels hold {len(placer.placed)}, not {count}")
    return np.array(placer.placed)


def cluster_shape(count: int) -> tuple[int, int]:
    """CPFA-ARGoS's clusters hold ClusterWidthX x ClusterLengthY items each, all four the
    same: a near-square cols x rows lattice holding exactly count / 4."""
    if count % CLUSTERS:
        raise PlacementError(f"resources: CPFA-ARGoS's 4 clusters cannot hold {count} (not a multiple of 4)")
    each = count // CLUSTERS
    cols = next(c for c in range(int(each**0.5 + 1e-9), 0, -1) if each % c == 0)
    cols = max(cols, each // cols)
    return cols, each // cols
