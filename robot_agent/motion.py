"""Motion primitives: wall points, the correlated random walk, grid cells and spirals."""

from __future__ import annotations

import math

import numpy as np

from protocol.geometry import wrap

TWO_PI = 2 * math.pi
# The block's 9 cells, counter-clockwise from the centre (GCFA, paper Fig. 3b).
BLOCK_ORDER = ((0, 0), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))
# The 8 points around a spiral centre, counter-clockwise from east.
SPIRAL_ANGLES = tuple(k * math.pi / 4 for k in range(8))


def wall_point(half: float, rng: np.random.Generator) -> tuple[float, float]:
    """A uniform point on a uniformly chosen wall of the forage range [-half, half]^2."""
    wall = int(rng.integers(4))
    s = float(rng.uniform(-half, half))
    return ((half, s), (-half, s), (s, half), (s, -half))[wall]


def uninformed_turn(sigma: float, rng: np.random.Generator) -> float:
    return float(rng.normal(0.0, sigma))


def informed_turn(kind: str, sigma: float, decay: float, steps: int, rng: np.random.Generator) -> float:
    """Turn of the informed walk after ``steps`` informed steps (docs/model.md).

    looping (paper code base): w ~ N(0, sigma), turn = wrap(w + (2pi - w) e^(-decay t));
    spread (canonical): turn ~ N(0, (4pi - sigma) e^(-decay t) + sigma), wrapped.
    """
    if kind == "looping":
        w = float(rng.normal(0.0, sigma))
        return float(wrap(w + (TWO_PI - w) * math.exp(-decay * steps)))
    spread = (4 * math.pi - sigma) * math.exp(-decay * steps) + sigma
    return float(wrap(float(rng.normal(0.0, spread))))


def step_target(x: float, y: float, heading: float, step: float, half: float):
    """The next walk point; a step that would leave the forage range is reflected."""
    tx, ty = x + step * math.cos(heading), y + step * math.sin(heading)
    if abs(tx) > half:
        heading = math.pi - heading
    if abs(ty) > half:
        heading = -heading
    tx = min(max(x + step * math.cos(heading), -half), half)
    ty = min(max(y + step * math.sin(heading), -half), half)
    return (tx, ty), float(wrap(heading))


def cell_bounds(ix: int, iy: int, arena: float, cell: float, half: float):
    """A cell's rectangle clipped to the forage range: (x0, y0, x1, y1)."""
    x0 = -arena / 2 + ix * cell
    y0 = -arena / 2 + iy * cell
    return (max(x0, -half), max(y0, -half), min(x0 + cell, half), min(y0 + cell, half))


def block_cells(centre: tuple[int, int], n: int) -> list[tuple[int, int]]:
    """The block's cells in the fixed counter-clockwise order, those inside the grid."""
    cx, cy = centre
    return [(cx + dx, cy + dy) for dx, dy in BLOCK_ORDER if 0 <= cx + dx < n and 0 <= cy + dy < n]


def block_order(centre: tuple[int, int], side: int, n: int) -> list[tuple[int, int]]:
    """Cells of a side x side block around ``centre``: the 3 x 3 order of the paper for
    side 3; larger blocks ring by ring, each ring counter-clockwise from east."""
    if side == 3:
        return block_cells(centre, n)
    cx, cy = centre
    order = [(0, 0)]
    for r in range(1, side // 2 + 1):
        ring = [(dx, dy) for dx in range(-r, r + 1) for dy in range(-r, r + 1) if max(abs(dx), abs(dy)) == r]
        ring.sort(key=lambda d: math.atan2(d[1], d[0]) % TWO_PI)
        order += ring
    return [(cx + dx, cy + dy) for dx, dy in order if 0 <= cx + dx < n and 0 <= cy + dy < n]


def spiral_points(cx: float, cy: float, radius: float, half: float):
    """The spiral in one cell: its point, then 8 points around it counter-clockwise from
    east, skipping any outside the forage range."""
    pts = [(cx, cy)]
    for a in SPIRAL_ANGLES:
        px, py = cx + radius * math.cos(a), cy + radius * math.sin(a)
        if abs(px) <= half and abs(py) <= half:
            pts.append((px, py))
    return pts


def poisson_cdf(k: int, lam: float) -> float:
    """P(X <= k) for X ~ Poisson(lam)."""
    term = math.exp(-lam)
    total = term
    for i in range(1, k + 1):
        term *= lam / i
        total += term
    return min(total, 1.0)


def next_multiple(tick: int, period: int) -> int:
    """The first tick after ``tick`` that is a multiple of ``period`` (a global gate)."""
    return (tick // period + 1) * period


def lane_count(y0: float, y1: float, spacing: float) -> int:
    """Lanes across [y0, y1] at most ``spacing`` apart, each covering spacing / 2 either side."""
    return max(1, math.ceil((y1 - y0) / spacing - 1e-9))


def sweep_point(bounds, lanes: int, flip_x: bool, flip_y: bool, w: int, inset: float, phase: float = 0.0):
    """Waypoint ``w`` (0 .. 2 * lanes - 1) of a boustrophedon over the rectangle ``bounds``:
    lanes along x, entered from the corner given by the flips, shifted across by ``phase``
    lane spacings, each lane end ``inset`` inside the rectangle's x range (< 0: beyond)."""
    x0, y0, x1, y1 = bounds
    lane, end = divmod(w, 2)
    k = lanes - 1 - lane if flip_y else lane
    y = y0 + (k + 0.5 + phase) * (y1 - y0) / lanes
    inset = min(inset, (x1 - x0) / 2)
    east = bool(end) ^ bool(lane % 2) ^ flip_x
    return (x1 - inset if east else x0 + inset), y
