"""What a body senses: the nearest obstacle's bearing, resources within reach and around a find."""

from __future__ import annotations

import math

import numpy as np
from numpy import empty

from world import kernels

FAR = complex(1e9, 1e9)  # where a resource out of the arena is kept: beyond every sensor's reach
NO_GAPS = np.empty(0)  # the kernels' "none": no obstacles, no pairs screened
NO_PAIRS = np.empty(0, dtype=np.int64)
NO_OBSTACLE = np.empty((0, 3))


class ProximitySensor:
    """Senses, for every body, the nearest wall, obstacle or body within ``proximity`` of
    its surface.

    Body pairs are screened (each body's nearest, kernels.nearest_pairs) only when two
    bodies could have come that close: after a screen whose closest pair had a surface gap g, no
    pair can close in on ``proximity`` for (g - proximity) / (2 * max_closing) ticks.
    The walls and obstacles likewise, with (g - proximity) / max_closing. The answer is the
    same as screening every tick, at a fraction of the cost.
    """

    FUSED = True  # its bearings are kernels.bearings: without obstacles, kernels.sense does the tick

    def __init__(self, radius: float, proximity: float, half: float, max_step: float, obstacles=None):
        self._schedule = np.zeros(2, dtype=np.int64)
        self._work = self._order = None
        self.radius = radius
        self.proximity = proximity
        self.half = half
        self.obstacles = obstacles if obstacles else None  # protocol.obstacles.Obstacles
        self.max_closing = 2.0 * max_step  # bodies can be pushed: a margin of 2 on their speed
        self.next_screen = 0  # (held in _schedule, which kernels.sense moves on)
        self.next_walls = 0

    @property
    def next_walls(self) -> int:
        return int(self._schedule[0])

    @next_walls.setter
    def next_walls(self, tick: int) -> None:
        self._schedule[0] = tick

    @property
    def next_screen(self) -> int:
        return int(self._schedule[1])

    @next_screen.setter
    def next_screen(self, tick: int) -> None:
        self._schedule[1] = tick

    def sense(self, tick: int, z, heading, asking=None) -> dict[int, float]:
        """{body index: bearing of its nearest obstacle relative to its heading}, for the
        bodies in the boolean mask ``asking`` (all when None)."""
        if self.FUSED and self.obstacles is None:  # the screens and the bearings in one call
            n = len(z)
            if self._work is None or len(self._work[0]) != n:  # near, pair_near, js, dmin; found, bearing
                i64 = np.int64
                self._work = (empty(n, bool), empty(n, bool), empty(n, i64), empty(n), empty(n, i64), empty(n))
            ask = np.ones(n, dtype=bool) if asking is None else asking
            found, bearing = self._work[4], self._work[5]
            k = kernels.sense(
                tick, z, heading, ask, self._schedule, self.radius, self.proximity, self.half, self.max_closing,
                self._work[:4], self._order_of(n), found, bearing,
            )  # fmt: skip
            return dict(zip(found[:k].tolist(), bearing[:k].tolist())) if k else {}
        if tick < self.next_walls and tick < self.next_screen:
            return {}
        near = self._near_walls(tick, z)
        pairs = self._nearest_pairs(tick, z) if len(z) > 1 and tick >= self.next_screen else None
        if pairs is not None:
            near |= pairs[2]
        if asking is not None:
            near &= asking  # after the schedule above, which must not depend on who asks
        if not np.count_nonzero(near):
            return {}
        return self._bearings(near, z, heading, pairs)

    def _order_of(self, n: int) -> np.ndarray:
        """The bodies in order of x as the last pair screen left them (kernels.sort_by_x)."""
        if self._order is None or len(self._order) != n:
            self._order = np.arange(n)
        return self._order

    def _near_walls(self, tick: int, z):
        """Which bodies are within sensing range of a wall or an obstacle; with none, when
        to look again."""
        r, prox = self.radius, self.proximity
        near = np.empty(len(z), dtype=bool)
        gaps = NO_GAPS if self.obstacles is None else self.obstacles.gap(z.real + 1j * z.imag)
        count, least = kernels.near_walls(z, self.half, gaps, r + prox, near)
        if not count:
            self.next_walls = tick + max(1, int((least - r - prox) / self.max_closing))
        return near

    def _nearest_pairs(self, tick: int, z):
        """(each body's nearest other body, its distance, whether it is within range), and
        when to screen the pairs again."""
        r, prox, n = self.radius, self.proximity, len(z)
        js, nearest, pair_near = np.empty(n, dtype=np.int64), np.empty(n), np.empty(n, dtype=bool)
        count, least = kernels.nearest_pairs(z, 2 * r + prox, self._order_of(n), js, nearest, pair_near)
        if count:
            self.next_screen = tick + 1
        else:
            self.next_screen = tick + max(1, int((least - 2 * r - prox) / (2 * self.max_closing)))
        return js, nearest, pair_near

    def _bearings(self, near, z, heading, pairs) -> dict[int, float]:
        """The bearing of the nearest obstacle (wall, obstacle or body) of each body in ``near``."""
        obstacle = NO_OBSTACLE
        if self.obstacles is not None:  # each near one's nearest obstacle point
            idx = near.nonzero()[0]
            o_gap, o_at = self.obstacles.nearest(z.real[idx] + 1j * z.imag[idx])
            obstacle = np.zeros((len(z), 3))
            obstacle[idx, 0], obstacle[idx, 1], obstacle[idx, 2] = o_gap, o_at.real, o_at.imag
        with_pairs = pairs is not None
        js, dmin = (pairs[0], pairs[1]) if with_pairs else (NO_PAIRS, NO_GAPS)
        found, bearing = np.empty(len(z), dtype=np.int64), np.empty(len(z))
        k = kernels.bearings(
            near, z, heading, with_pairs, js, dmin, obstacle, self.radius, self.proximity, self.half, found, bearing
        )
        return dict(zip(found[:k].tolist(), bearing[:k].tolist()))


def nearest_within(z: complex, points: np.ndarray, r: float) -> int:
    """Index of the nearest point (complex array) within r of z, or -1."""
    return kernels.nearest_within(z, points, r)


def first_within(z: complex, points: np.ndarray, r: float) -> int:
    """Index of the first point (complex array) in the array's order within r of z, or -1."""
    return kernels.first_within(z, points, r)


def count_within(z: complex, points: np.ndarray, r: float) -> int:
    return kernels.count_within(z, points, r)


# The foot-bot's proximity ring (ARGoS plugins/robots/foot-bot/simulator/footbot_entity.cpp:
# 24 rays from the body's edge, the first at 7.5 degrees, 0.1 m long) and its reading
# (footbot_proximity_default_sensor.cpp:22-29).
RING_RAYS = 24
RING_START_RAD = math.pi / 24
NEAR_READING_M = 0.009889556


def ring_reading(t):
    """A ray's reading at distance t (a float or an array of them)."""
    with np.errstate(divide="ignore"):
        return np.where(t < NEAR_READING_M, 1.0, 0.0100527 / (t + 0.000163144))


class RingProximitySensor(ProximitySensor):
    """``sensing.proximity = "ring"``: the bearing CPFA-ARGoS's avoidance reads, the angle of
    the mean of the ring's 24 readings as vectors along their rays (BaseController.cpp:
    325-339), for the bodies whose rays hit a wall face, an obstacle or another body. Same
    screening as the nearest-obstacle sensor: a ray reaches exactly the proximity range."""

    FUSED = False  # its own bearings

    def __init__(self, radius: float, proximity: float, half: float, max_step: float, face: float, obstacles=None):
        super().__init__(radius, proximity, half, max_step, obstacles)
        self.face = face  # where the walls' faces are (|x| or |y|)
        self.ray_angles = RING_START_RAD + np.arange(RING_RAYS) * (2 * math.pi / RING_RAYS)

    def _bearings(self, near, z, heading, pairs) -> dict[int, float]:
        r, reach, face = self.radius, self.proximity, self.face
        idx = near.nonzero()[0]
        u = np.exp(1j * (heading[idx, None] + self.ray_angles))  # each ray's direction, a row a body
        q = z[idx, None] + r * u  # where each ray starts, on the body's edge
        t = np.full(u.shape, np.inf)  # each ray's distance to what it hits
        for wall, start, along in (
            (face, q.real, u.real),
            (-face, q.real, u.real),
            (face, q.imag, u.imag),
            (-face, q.imag, u.imag),
        ):
            with np.errstate(divide="ignore", invalid="ignore"):
                hit = (wall - start) / along
            np.minimum(t, np.where((hit >= 0) & (along * wall > 0), hit, np.inf), out=t)
        if self.obstacles is not None:
            np.minimum(t, self.obstacles.ray_hits(q, u), out=t)
        d = np.abs(z[None, :] - z[idx, None])
        d[np.arange(len(idx)), idx] = np.inf
        rows, others = np.nonzero(d <= 2 * r + reach)  # (sensing body, other body) pairs
        if len(rows):
            f = q[rows] - z[others, None]
            b = (f * u[rows].conjugate()).real  # f . u
            c = np.abs(f) ** 2 - r * r
            disc = b * b - c
            with np.errstate(invalid="ignore"):
                hit = np.where(c <= 0, 0.0, -b - np.sqrt(disc))
            np.minimum.at(t, rows, np.where((disc >= 0) & (hit >= 0), hit, np.inf))
        seen = t <= reach
        readings = ring_reading(t)
        rays = np.exp(1j * self.ray_angles)
        found = {}
        for k in np.flatnonzero(seen.any(axis=1)).tolist():
            ray = seen[k]
            # the seen rays alone, summed as one short array: the same sum, bit for bit
            v = (readings[k, ray] * rays[ray]).sum() / RING_RAYS
            if v != 0:
                found[int(idx[k])] = math.atan2(v.imag, v.real)
        return found
