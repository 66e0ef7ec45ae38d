"""What a body senses: the nearest obstacle's bearing, resources within reach and around a find."""

from __future__ import annotations

import numpy as np

from robot_agent.firmware import wrap


def obstacle_bearings(x, y, heading, radius: float, proximity: float, half: float):
    """Bearing (relative to heading) of the nearest wall or body within ``proximity`` of
    each body's surface; NaN where there is none."""
    n = len(x)
    best = np.full(n, np.inf)
    ox = np.zeros(n)
    oy = np.zeros(n)
    reach = radius + proximity
    # walls: the closest point on each of the four walls
    for wx, wy, gap in ((half, y, half - x), (-half, y, x + half),
                        (x, half, half - y), (x, -half, y + half)):
        closer = gap < best
        best = np.where(closer, gap, best)
        ox = np.where(closer, wx, ox)
        oy = np.where(closer, wy, oy)
    best_surface = best - radius
    if n > 1:
        dx = x[None, :] - x[:, None]
        dy = y[None, :] - y[:, None]
        d = np.hypot(dx, dy)
        np.fill_diagonal(d, np.inf)
        j = d.argmin(axis=1)
        dj = d[np.arange(n), j] - 2 * radius
        closer = dj < best_surface
        best_surface = np.where(closer, dj, best_surface)
        ox = np.where(closer, x[j], ox)
        oy = np.where(closer, y[j], oy)
    bearing = wrap(np.arctan2(oy - y, ox - x) - heading)
    return np.where(best_surface <= proximity + 1e-12, bearing, np.nan), reach


def nearest_within(px: float, py: float, points: np.ndarray, alive: np.ndarray, r: float):
    """Index of the nearest alive point within r of (px, py), or -1."""
    d2 = (points[:, 0] - px) ** 2 + (points[:, 1] - py) ** 2
    d2 = np.where(alive, d2, np.inf)
    k = int(d2.argmin())
    return k if d2[k] <= r * r else -1


def count_within(px: float, py: float, points: np.ndarray, alive: np.ndarray, r: float) -> int:
    d2 = (points[:, 0] - px) ** 2 + (points[:, 1] - py) ** 2
    return int(np.count_nonzero(alive & (d2 <= r * r)))
