"""Resource placements: random, clustered and power-law (docs/model.md, "Resource layouts").

All placements keep resources inside the forage range, at least
``MIN_SPACING_M`` apart and clear of the nest (and of the obstacles, when a ``free``
rule is given: a draw it refuses is drawn again), and draw from the generator
handed in, so a seed gives one layout whatever the algorithm.
"""

from __future__ import annotations

import math

import numpy as np

from protocol.scenario import ScenarioError

MIN_SPACING_M = 0.10  # docs/model.md: resources at least 0.10 m apart
NEST_CLEARANCE_M = 0.30  # docs/model.md: none within 0.30 m of the nest centre
CLUSTER_SPACING_M = 0.15  # docs/model.md: cluster lattice spacing
CLUSTERS = 4  # docs/model.md: clustered = 4 clusters of N/4
MAX_TRIES = 100_000


class PlacementError(ScenarioError):
    """The resources cannot be placed in this arena (a scenario that cannot be run)."""


def place(distribution: str, count: int, half: float, rng: np.random.Generator, free=None) -> np.ndarray:
    """Return ``count`` resource positions, shape (count, 2), inside [-half, half]^2;
    ``free(points)``, if given, says whether an (m, 2) array of positions may be used."""
    if distribution == "random":
        return place_random(count, half, rng, free)
    return place_clusters(*clusters(distribution, count), half, rng, free)


def clusters(distribution: str, count: int) -> tuple[list[tuple[int, int]], list[int]]:
    """The distribution's clusters in the layout's order: each one's (cols, rows) and item
    count (``random``: ``count`` clusters of one); a cluster's items are consecutive."""
    if distribution == "random":
        return [(1, 1)] * count, [1] * count
    if distribution == "clustered":
        sizes = [count // CLUSTERS + (1 if i < count % CLUSTERS else 0) for i in range(CLUSTERS)]
        sizes = [s for s in sizes if s]
        return [_near_square(s) for s in sizes], sizes
    if distribution == "powerlaw":
        return powerlaw_clusters(count)
    raise PlacementError(f"distribution: unknown {distribution!r}")


def place_random(count: int, half: float, rng: np.random.Generator, free=None) -> np.ndarray:
    placed = np.empty((0, 2))
    for _ in range(MAX_TRIES):
        if len(placed) == count:
            return placed
        p = rng.uniform(-half, half, size=2)
        if _clear_of_nest(p) and _spaced(p[None, :], placed) and (free is None or free(p[None, :])):
            placed = np.vstack([placed, p])
    raise PlacementError(f"resources: could not place {count} random resources in the arena")


def place_one(half: float, rng: np.random.Generator, placed: np.ndarray, free=None, tries: int = MAX_TRIES):
    """One more position by the random rule (clear of the nest, spaced from ``placed``,
    an (m, 2) array, and ``free``), or None if ``tries`` draws found none."""
    for _ in range(tries):
        p = rng.uniform(-half, half, size=2)
        if _clear_of_nest(p) and _spaced(p[None, :], placed) and (free is None or free(p[None, :])):
            return p
    return None


def _near_square(n: int) -> tuple[int, int]:
    """Columns and rows of a near-square lattice holding n (48/4 = 12 -> 4 x 3)."""
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    return cols, rows


def powerlaw_clusters(count: int) -> tuple[list[tuple[int, int]], list[int]]:
    """The canonical power-law construction: cluster shapes and item counts, level by level.

    The smallest p >= 1 with 4^p + p*4^p >= N gives R = p + 1 levels; level h has
    4^h square clusters of side 2^(R-1-h); each level gets N/R items (remainder to the
    first levels), filling cluster by cluster and stopping when its share is placed.
    """
    p = 1
    while 4**p + p * 4**p < count:
        p += 1
    levels = p + 1
    shapes: list[tuple[int, int]] = []
    sizes: list[int] = []
    for h in range(levels):
        share = count // levels + (1 if h < count % levels else 0)
        side = 2 ** (levels - 1 - h)
        for _ in range(4**h):
            if share <= 0:
                break
            n = min(share, side * side)
            shapes.append((side, math.ceil(n / side)))
            sizes.append(n)
            share -= n
    return shapes, sizes


def place_clusters(shapes, sizes, half: float, rng: np.random.Generator, free=None) -> np.ndarray:
    """Place lattice clusters (cols x rows at CLUSTER_SPACING_M) with a uniform corner each.

    Clusters are placed largest first; a cluster may not come within MIN_SPACING_M of
    another cluster's bounding box, nor of the nest clearance.
    """
    order = sorted(range(len(shapes)), key=lambda i: -sizes[i])
    placed_boxes: list[tuple[float, float, float, float]] = []
    points: dict[int, np.ndarray] = {}
    for i in order:
        offsets = _lattice(shapes[i][0], sizes[i])
        w, h = offsets[:, 0].max(), offsets[:, 1].max()
        for _ in range(MAX_TRIES):
            corner = rng.uniform([-half, -half], [half - w, half - h])
            box = (corner[0], corner[1], corner[0] + w, corner[1] + h)
            pts = corner + offsets
            if not all(_clear_of_nest(q) for q in pts):
                continue
            if any(_boxes_close(box, other) for other in placed_boxes):
                continue
            if free is not None and not free(pts):
                continue
            placed_boxes.append(box)
            points[i] = pts
            break
        else:
            raise PlacementError(f"resources: could not place a {shapes[i]} cluster in the arena")
    return np.vstack([points[i] for i in range(len(shapes))])


def place_cluster(
    cols: int, n: int, half: float, rng: np.random.Generator, placed: np.ndarray, free=None, tries: int = MAX_TRIES
):
    """One more cluster of ``n`` items, ``cols`` to a row, by the clustered rule: a uniform
    corner, every item clear of the nest and ``free``, and no position of ``placed`` (an
    (m, 2) array) within MIN_SPACING_M of its box; an (n, 2) array, or None if ``tries``
    draws found none. A cluster of one is a position by the random rule (place_one)."""
    if n == 1:
        p = place_one(half, rng, placed, free, tries)
        return None if p is None else p[None, :]
    offsets = _lattice(cols, n)
    w, h = offsets[:, 0].max(), offsets[:, 1].max()
    m = MIN_SPACING_M
    for _ in range(tries):
        corner = rng.uniform([-half, -half], [half - w, half - h])
        pts = corner + offsets
        if not all(_clear_of_nest(q) for q in pts):
            continue
        if len(placed):
            x, y = placed[:, 0], placed[:, 1]
            near = (x > corner[0] - m) & (x < corner[0] + w + m) & (y > corner[1] - m) & (y < corner[1] + h + m)
            if near.any():
                continue
        if free is not None and not free(pts):
            continue
        return pts
    return None


def _lattice(cols: int, n: int) -> np.ndarray:
    """A cluster's item offsets from its lower-left corner, row by row, CLUSTER_SPACING_M apart."""
    return np.array([(k % cols, k // cols) for k in range(n)], dtype=float) * CLUSTER_SPACING_M


def _clear_of_nest(p: np.ndarray) -> bool:
    return float(p[0] * p[0] + p[1] * p[1]) >= NEST_CLEARANCE_M**2


def _spaced(p: np.ndarray, placed: np.ndarray) -> bool:
    if len(placed) == 0:
        return True
    d2 = ((placed - p) ** 2).sum(axis=1)
    return bool(d2.min() >= MIN_SPACING_M**2)


def _boxes_close(a, b) -> bool:
    m = MIN_SPACING_M
    return not (a[2] + m <= b[0] or b[2] + m <= a[0] or a[3] + m <= b[1] or b[3] + m <= a[1])
