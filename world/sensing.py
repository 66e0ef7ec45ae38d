"""What a body senses: the nearest obstacle's bearing, resources within reach and around a find."""

from __future__ import annotations

import math

import numpy as np


class ProximitySensor:
    """Senses, for every body, the nearest wall or body within ``proximity`` of its surface.

    Body pairs are screened with a full distance matrix only when two bodies could
    have come that close: after a screen whose closest pair had a surface gap g, no
    pair can close in on ``proximity`` for (g - proximity) / (2 * max_closing) ticks.
    The walls likewise, with (g - proximity) / max_closing. The answer is the same as
    screening every tick, at a fraction of the cost.
    """

    def __init__(self, radius: float, proximity: float, half: float, max_step: float):
        self.radius = radius
        self.proximity = proximity
        self.half = half
        self.max_closing = 2.0 * max_step  # bodies can be pushed: a margin of 2 on their speed
        self.next_screen = 0
        self.next_walls = 0

    def sense(self, tick: int, z, heading, asking=None) -> dict[int, float]:
        """{body index: bearing of its nearest obstacle relative to its heading}, for the
        bodies in the boolean mask ``asking`` (all when None)."""
        if tick < self.next_walls and tick < self.next_screen:
            return {}
        x, y = z.real, z.imag
        near = self._near_walls(tick, x, y)
        pairs = self._nearest_pairs(tick, z) if len(z) > 1 and tick >= self.next_screen else None
        if pairs is not None:
            near |= pairs[2]
        if asking is not None:
            near &= asking  # after the schedule above, which must not depend on who asks
        if not np.count_nonzero(near):
            return {}
        return self._bearings(near, x, y, heading, pairs)

    def _near_walls(self, tick: int, x, y):
        """Which bodies are within sensing range of a wall; with none, when to look again."""
        r, prox = self.radius, self.proximity
        wall_gap = self.half - np.maximum(np.abs(x), np.abs(y))
        near = wall_gap <= r + prox
        if not np.count_nonzero(near):
            gap = float(wall_gap.min()) - r
            self.next_walls = tick + max(1, int((gap - prox) / self.max_closing))
        return near

    def _nearest_pairs(self, tick: int, z):
        """(each body's nearest other body, its distance, whether it is within range), and
        when to screen the pairs again."""
        r, prox = self.radius, self.proximity
        d = np.abs(z[None, :] - z[:, None])
        d.flat[:: len(z) + 1] = np.inf  # the diagonal: np.fill_diagonal, without its checks
        js = d.argmin(axis=1)
        nearest = d[np.arange(len(z)), js]  # d.min(axis=1), at a third of its cost
        pair_near = nearest <= 2 * r + prox
        if np.count_nonzero(pair_near):
            self.next_screen = tick + 1
        else:
            gap = float(nearest.min()) - 2 * r
            self.next_screen = tick + max(1, int((gap - prox) / (2 * self.max_closing)))
        return js, nearest, pair_near

    def _bearings(self, near, x, y, heading, pairs) -> dict[int, float]:
        """The bearing of the nearest obstacle (wall or body) of each body in ``near``."""
        r, prox, h = self.radius, self.proximity, self.half
        found = {}
        # plain floats from here on: the same values, without a numpy scalar per access
        xs, ys, hs = x.tolist(), y.tolist(), heading.tolist()
        if pairs is not None:
            js, dmin = pairs[0].tolist(), pairs[1].tolist()
        for i in near.nonzero()[0].tolist():
            xi, yi = xs[i], ys[i]
            gap, ox, oy = min(((h - xi, h, yi), (xi + h, -h, yi), (h - yi, xi, h), (yi + h, xi, -h)))
            gap -= r
            if pairs is not None:
                dj = dmin[i] - 2 * r
                if dj < gap:
                    j = js[i]
                    gap, ox, oy = dj, xs[j], ys[j]
            if gap <= prox + 1e-12:
                b = math.atan2(oy - yi, ox - xi) - hs[i]
                found[i] = (b + math.pi) % (2 * math.pi) - math.pi
        return found


def nearest_within(z: complex, points: np.ndarray, r: float) -> int:
    """Index of the nearest point (complex array) within r of z, or -1."""
    d = np.abs(points - z)
    k = int(d.argmin())
    return k if d[k] <= r else -1


def count_within(z: complex, points: np.ndarray, r: float) -> int:
    return int(np.count_nonzero(np.abs(points - z) <= r))
