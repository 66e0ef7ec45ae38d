"""Obstacles in the arena: boxes, circles and polygons, static walls every body meets;
and the arena's own shape, a boundary inside its square.

A scenario lists them (``[[obstacles]]`` tables: ``box = [x0, y0, x1, y1]``,
``circle = [x, y, r]`` or ``polygon = [[x, y], ...]``, metres from the nest centre). A
box's or polygon's edges are walls ``THICKNESS_M`` in radius, as the arena's own; a
circle is solid. A ``[boundary]`` table (a box or a polygon) walls the arena in to that
shape: its edges are walls too, and all outside it is blocked, so that an arena may be a
rectangle of any proportions or any polygon, with the nest anywhere inside it. The world
builds them into its physics and its proximity sensors from this one ``Obstacles``
geometry, resources are never placed in or against them, and the server knows which
grid cells they cover (``covered_cells``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

THICKNESS_M = 0.01  # an edge's radius: the arena's wall segments' (world.physics.WALL_RADIUS_M)
MAX_OBSTACLES = 256  # a scenario's obstacles and a polygon's vertices are bounded
MAX_VERTICES = 64
KINDS = ("box", "circle", "polygon")


class ObstacleError(ValueError):
    """An obstacle that cannot be: the message names it (``obstacles[k]``) and why."""


@dataclass(frozen=True)
class Obstacle:
    kind: str  # box | circle | polygon
    points: tuple[tuple[float, float], ...]  # the outline's vertices in order (box: its corners); circle: its centre
    radius: float = 0.0  # a circle's

    def to_dict(self) -> dict[str, list]:
        if self.kind == "circle":
            return {"circle": [*self.points[0], self.radius]}
        if self.kind == "box":
            (x0, y0), _, (x1, y1), _ = self.points
            return {"box": [x0, y0, x1, y1]}
        return {"polygon": [list(p) for p in self.points]}

    def extent(self) -> tuple[float, float, float, float]:
        """Its bounding box (x0, y0, x1, y1)."""
        if self.kind == "circle":
            (x, y), r = self.points[0], self.radius
            return x - r, y - r, x + r, y + r
        xs, ys = [p[0] for p in self.points], [p[1] for p in self.points]
        return min(xs), min(ys), max(xs), max(ys)


def obstacle_of(item: Any, where: str) -> Obstacle:
    """One obstacle from its table (or an Obstacle as it is); any bad value is one
    ObstacleError naming ``where``."""
    if isinstance(item, Obstacle):
        item = item.to_dict()
    if not isinstance(item, dict) or len(item) != 1 or next(iter(item)) not in KINDS:
        raise ObstacleError(
            f"{where}: expected one of box = [x0, y0, x1, y1], circle = [x, y, r], polygon = [[x, y], ...]"
        )
    kind, value = next(iter(item.items()))
    if kind == "polygon":
        if not isinstance(value, (list, tuple)) or not 3 <= len(value) <= MAX_VERTICES:
            raise ObstacleError(f"{where}: a polygon is 3 to {MAX_VERTICES} [x, y] vertices")
        points = tuple(_pair(v, where) for v in value)
        _check_simple(points, where)
        return Obstacle("polygon", points)
    numbers = _numbers(value, 4 if kind == "box" else 3, where, kind)
    if kind == "circle":
        x, y, r = numbers
        if r <= 0:
            raise ObstacleError(f"{where}: a circle's radius must be positive, got {r}")
        return Obstacle("circle", ((x, y),), r)
    x0, y0, x1, y1 = numbers
    if not (x0 < x1 and y0 < y1):
        raise ObstacleError(f"{where}: a box is [x0, y0, x1, y1] with x0 < x1 and y0 < y1")
    return Obstacle("box", ((x0, y0), (x1, y0), (x1, y1), (x0, y1)))


def _numbers(value: Any, n: int, where: str, kind: str) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ObstacleError(f"{where}: a {kind} is {n} numbers")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ObstacleError(f"{where}: expected finite numbers, got {v!r}")
        out.append(float(v))
    return tuple(out)


def _pair(v: Any, where: str) -> tuple[float, float]:
    x, y = _numbers(v, 2, where, "vertex")
    return x, y


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _check_simple(points, where: str) -> None:
    """A polygon's outline must enclose an area and not cross itself."""
    k = len(points)
    edges = [(points[i], points[(i + 1) % k]) for i in range(k)]
    for i in range(k):
        for j in range(i + 1, k):
            if j == i + 1 or (i == 0 and j == k - 1):
                continue  # neighbours share a vertex
            (a, b), (c, d) = edges[i], edges[j]
            if _segments_meet(a, b, c, d):
                raise ObstacleError(f"{where}: the polygon crosses itself (edges {i} and {j})")
    area = sum(_cross((0.0, 0.0), points[i], points[(i + 1) % k]) for i in range(k)) / 2
    if abs(area) < 1e-9:
        raise ObstacleError(f"{where}: the polygon encloses no area")


def _segments_meet(a, b, c, d) -> bool:
    d1, d2, d3, d4 = _cross(c, d, a), _cross(c, d, b), _cross(a, b, c), _cross(a, b, d)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and d1 and d2 and d3 and d4:
        return True

    def on(p, q, r):  # r on segment pq, given collinear
        return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(p[1], q[1])

    return (
        (d1 == 0 and on(c, d, a)) or (d2 == 0 and on(c, d, b)) or (d3 == 0 and on(a, b, c)) or (d4 == 0 and on(a, b, d))
    )


def obstacles_of(items: Any) -> tuple[Obstacle, ...]:
    """A scenario's ``obstacles`` as a tuple of Obstacles."""
    if not isinstance(items, (list, tuple)):
        raise ObstacleError("obstacles: expected a list of obstacle tables")
    if len(items) > MAX_OBSTACLES:
        raise ObstacleError(f"obstacles: at most {MAX_OBSTACLES}, got {len(items)}")
    return tuple(obstacle_of(item, f"obstacles[{k}]") for k, item in enumerate(items))


def boundary_of(item: Any) -> Obstacle | None:
    """A scenario's ``boundary``: a box or a polygon (None: the arena's square alone)."""
    if item is None or item == {} or item == ():
        return None
    shape = obstacle_of(item, "boundary")
    if shape.kind == "circle":
        raise ObstacleError("boundary: a box or a polygon (a round arena: a polygon of up to 64 vertices)")
    return shape


def check_in_arena(
    obstacles: tuple[Obstacle, ...], arena_m: float, clear_m: float, boundary: Obstacle | None = None
) -> None:
    """Each obstacle, and the boundary, inside the arena's square, and none within
    ``clear_m`` of the nest centre (the nest and the robots' start lattice stay open)."""
    h = arena_m / 2
    centre = np.zeros(1, dtype=complex)
    if boundary is not None:
        x0, y0, x1, y1 = boundary.extent()
        if x0 < -h or y0 < -h or x1 > h or y1 > h:
            raise ObstacleError(f"boundary: reaches past the arena's square (±{h:g} m): make arena_m larger")
        edges = Obstacles((), boundary)
        if edges.inside(centre)[0] or edges.gap(centre)[0] < clear_m:
            raise ObstacleError(
                f"boundary: the nest must lie inside it, at least {clear_m:.2f} m from its edges "
                "(the nest and the robots' start lattice must stay open)"
            )
    shapes = Obstacles(obstacles)
    for k, o in enumerate(obstacles):
        x0, y0, x1, y1 = o.extent()
        if x0 < -h or y0 < -h or x1 > h or y1 > h:
            raise ObstacleError(f"obstacles[{k}]: reaches past the arena's edge (±{h:g} m)")
        gap = float(Obstacles((o,)).gap(np.zeros(1, dtype=complex))[0])
        if gap < clear_m or shapes.inside(np.zeros(1, dtype=complex))[0]:
            raise ObstacleError(
                f"obstacles[{k}]: blocks the nest (it comes within {clear_m:.2f} m of the centre, "
                "where the nest and the robots' start lattice must stay open)"
            )


class Obstacles:
    """The obstacles' geometry, and the boundary's, over whole arrays of points (complex
    x + iy): the boundary's edges are walls as an obstacle's are, and outside it counts as
    inside an obstacle."""

    def __init__(self, obstacles: tuple[Obstacle, ...], boundary: Obstacle | None = None):
        self.items = obstacles
        self.boundary = boundary
        polys = [o for o in obstacles if o.kind != "circle"] + ([boundary] if boundary is not None else [])
        a, b, owner = [], [], []
        for k, o in enumerate(polys):
            pts = [complex(*p) for p in o.points]
            a += pts
            b += pts[1:] + pts[:1]
            owner += [k] * len(pts)
        self.a, self.b = np.array(a, dtype=complex), np.array(b, dtype=complex)  # edges, a -> b
        self.owner = np.array(owner, dtype=np.int64)  # the polygon of each edge
        self.polygons = len(polys)
        circles = [o for o in obstacles if o.kind == "circle"]
        self.c = np.array([complex(*o.points[0]) for o in circles], dtype=complex)
        self.r = np.array([o.radius for o in circles], dtype=float)

    def __bool__(self) -> bool:
        return bool(self.items) or self.boundary is not None

    @property
    def walls(self) -> tuple[Obstacle, ...]:
        """Every shape whose outline is a wall: the obstacles, then the boundary."""
        return self.items + ((self.boundary,) if self.boundary is not None else ())

    def nearest(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For each point: the distance to the nearest obstacle (an edge's centre line, as
        the arena's walls are measured, or a circle's surface) and that nearest point."""
        best = np.full(len(z), np.inf)
        at = np.full(len(z), complex(np.inf, np.inf))
        if len(self.a):
            d = self.b - self.a
            s = ((z[:, None] - self.a) * d.conj()).real / (d * d.conj()).real
            p = self.a + np.clip(s, 0.0, 1.0) * d  # each point's nearest point on each edge
            dist = np.abs(z[:, None] - p)
            j = dist.argmin(axis=1)
            rows = np.arange(len(z))
            best, at = dist[rows, j], p[rows, j]
        if len(self.c):
            f = z[:, None] - self.c
            dist = np.abs(f) - self.r
            j = dist.argmin(axis=1)
            rows = np.arange(len(z))
            closer = dist[rows, j] < best
            on = self.c[j] + f[rows, j] / np.maximum(np.abs(f[rows, j]), 1e-12) * self.r[j]
            best, at = np.where(closer, dist[rows, j], best), np.where(closer, on, at)
        return best, at

    def gap(self, z: np.ndarray) -> np.ndarray:
        """Each point's distance to the nearest obstacle (``nearest``'s)."""
        return self.nearest(z)[0]

    def inside(self, z: np.ndarray) -> np.ndarray:
        """Whether each point lies inside an obstacle (a polygon's outline or a circle)."""
        inside = np.zeros(len(z), dtype=bool)
        if len(self.a):
            x, y = z.real[:, None], z.imag[:, None]
            ax, ay, bx, by = self.a.real, self.a.imag, self.b.real, self.b.imag
            spans = (ay > y) != (by > y)
            with np.errstate(divide="ignore", invalid="ignore"):
                cross_x = ax + (y - ay) * (bx - ax) / (by - ay)
            crossings = spans & (x < cross_x)
            for k in range(self.polygons):  # even-odd, polygon by polygon (the boundary: outside it)
                odd = crossings[:, self.owner == k].sum(axis=1) % 2 == 1
                inside |= ~odd if self.boundary is not None and k == self.polygons - 1 else odd
        if len(self.c):
            inside |= (np.abs(z[:, None] - self.c) < self.r).any(axis=1)
        return inside

    def clear(self, z: np.ndarray, margin_m: float) -> np.ndarray:
        """Whether each point lies outside every obstacle, ``margin_m`` clear of its face."""
        return ~self.inside(z) & (self.gap(z) >= THICKNESS_M + margin_m) if self else np.ones(len(z), dtype=bool)

    def ray_hits(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """How far each ray (start q, unit direction u: arrays of one shape) runs before it
        meets an obstacle's face (inf: it meets none): an edge as a capsule of radius
        THICKNESS_M, a circle as its disc."""
        t = np.full(q.shape, np.inf)
        qf, uf = q[..., None], u[..., None]
        if len(self.a):
            d = self.b - self.a
            normal = 1j * d / np.abs(d) * THICKNESS_M
            for off in (normal, -normal):  # the capsule's two long faces
                a = self.a + off
                denom = (uf.conj() * d).imag
                w = a - qf
                with np.errstate(divide="ignore", invalid="ignore"):
                    hit = (w.conj() * d).imag / denom
                    s = (w.conj() * uf).imag / denom
                ok = (denom != 0) & (hit >= 0) & (s >= 0) & (s <= 1)
                np.minimum(t, np.where(ok, hit, np.inf).min(axis=-1), out=t)
            ends = np.concatenate([self.a, self.b])
            np.minimum(t, _ray_discs(qf, uf, ends, np.full(len(ends), THICKNESS_M)), out=t)
        if len(self.c):
            np.minimum(t, _ray_discs(qf, uf, self.c, self.r), out=t)
        return t


def _ray_discs(q, u, c, r) -> np.ndarray:
    """The distance along each ray to the first of the discs (centres c, radii r) it meets."""
    f = q - c
    b = (f * u.conj()).real
    cc = np.abs(f) ** 2 - r * r
    disc = b * b - cc
    with np.errstate(invalid="ignore"):
        hit = np.where(cc <= 0, 0.0, -b - np.sqrt(disc))
    return np.where((disc >= 0) & (hit >= 0), hit, np.inf).min(axis=-1)


def covered_cells(shapes: Obstacles, arena_m: float, cell_m: float) -> np.ndarray:
    """The grid's cells (an n x n bool array, [ix, iy]) whose centre lies inside an
    obstacle or outside the boundary: no robot can search them."""
    n = math.ceil(arena_m / cell_m - 1e-9)
    if not shapes:
        return np.zeros((n, n), dtype=bool)
    centres = (np.arange(n) + 0.5) * cell_m - arena_m / 2
    z = (centres[:, None] + 1j * centres[None, :]).ravel()  # [ix, iy] row-major
    return shapes.inside(z).reshape(n, n)
