"""Differential-drive disc bodies in a walled square arena with its obstacles, stepped by pymunk.

Bodies are velocity-controlled: each tick the firmware's forward speeds are
written for all bodies in one batch call, pymunk resolves contacts with walls
and other bodies, and the positions are read back in one batch call.
Positions are complex numbers (x + iy), so whole-swarm geometry is a few
numpy operations. Bodies have an infinite moment, so contacts never turn
them: the heading is integrated here from the commanded turn rate.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pymunk.batch as batch
from pymunk._chipmunk import ffi, lib

from protocol.obstacles import THICKNESS_M

WALL_RADIUS_M = THICKNESS_M  # thin wall segments, as the obstacles' edges
COLLISION_SLOP_M = 0.0005  # pymunk's default (0.1) assumes pixels; we work in metres
SOLVER_ITERATIONS = 10
FIELDS = batch.BodyFields.POSITION  # read; VELOCITY is written (same packing: x, y)


def obstacle_shapes(static: pymunk.Body, obstacles) -> list[pymunk.Shape]:
    """The static shapes of the scenario's obstacles (protocol.obstacles): a box's or a
    polygon's edges as wall segments, a circle as a disc."""
    shapes: list[pymunk.Shape] = []
    for o in obstacles:
        if o.kind == "circle":
            shapes.append(pymunk.Circle(static, o.radius, o.points[0]))
            continue
        for a, b in zip(o.points, o.points[1:] + o.points[:1]):
            shapes.append(pymunk.Segment(static, a, b, THICKNESS_M))
    return shapes


class Physics:
    def __init__(self, side: float, radius: float, starts: np.ndarray, obstacles=()):
        self.space = pymunk.Space()
        self.space.collision_slop = COLLISION_SLOP_M
        self.space.iterations = SOLVER_ITERATIONS
        h = side / 2
        corners = [(-h, -h), (h, -h), (h, h), (-h, h)]
        for a, b in zip(corners, corners[1:] + corners[:1]):
            wall = pymunk.Segment(self.space.static_body, a, b, WALL_RADIUS_M)
            wall.friction = 0.0
            self.space.add(wall)
        for shape in obstacle_shapes(self.space.static_body, obstacles):
            shape.friction = 0.0
            self.space.add(shape)
        self.bodies = []
        for x, y in starts:
            body = pymunk.Body(1.0, math.inf)
            body.position = (float(x), float(y))
            disc = pymunk.Circle(body, radius)
            disc.friction = 0.0
            self.space.add(body, disc)
            self.bodies.append(body)
        self.n = len(self.bodies)
        order = self._native_order()
        rows = np.flatnonzero(order >= 0)
        self._mine = rows  # the batch rows of our bodies (the static body has a row too)
        self._idx = order[rows]  # body index of each of those rows
        self._identity = bool((self._idx == np.arange(self.n)).all())
        if self._identity and len(rows) and (rows == np.arange(rows[0], rows[0] + len(rows))).all():
            self._mine = slice(int(rows[0]), int(rows[0]) + len(rows))  # one run of rows: a slice, not a gather
        self._vel = np.zeros(len(order), dtype=np.complex128)  # the static body's stays 0
        self._set_buf = batch.Buffer()
        self._set_buf.set_float_buf(self._vel.view(np.float64))
        self._get_buf = batch.Buffer()
        # The very C calls Space.step and batch.{set,get}_space_bodies make, set up once:
        # their per-call Python set-up was a sixth of a tick. Valid while no body or shape
        # is added or removed after construction and no post-step callback is used (none is).
        self._cp = self.space._space
        self._set = self._batched(batch.BodyFields.VELOCITY, self._set_buf)
        self._get = self._batched(FIELDS, self._get_buf)
        self._set_fn = ffi.addressof(lib, "pmSpaceBodySetIteratorFuncBatched")
        self._get_fn = ffi.addressof(lib, "pmSpaceBodyGetIteratorFuncBatched")
        self._view: tuple[object, np.ndarray] | None = None  # (C array, its numpy view)

    def _native_order(self) -> np.ndarray:
        """pymunk's batch records as indices into self.bodies; -1 marks the static body
        (the walls), which the batch includes too."""
        buf = batch.Buffer()
        batch.get_space_bodies(self.space, batch.BodyFields.BODY_ID, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.int64)
        by_id = {b.id: i for i, b in enumerate(self.bodies)}
        return np.array([by_id.get(int(k), -1) for k in ids])

    @staticmethod
    def _batched(fields, buf):
        data = ffi.new("pmBatchedData *")
        data.fields = fields.value
        data.floatArray = buf._float_arr
        data.intArray = buf._int_arr
        return data

    def step(self, velocity: np.ndarray, dt: float) -> np.ndarray:
        """Drive every body at the complex ``velocity`` (m/s) for dt; return positions."""
        self._vel[self._mine] = velocity if self._identity else velocity[self._idx]
        arr = self._set_buf._float_arr
        arr.num = 0  # records are applied from the start of the buffer
        lib.cpSpaceEachBody(self._cp, self._set_fn, self._set)
        arr.num = arr.max
        lib.cpSpaceStep(self._cp, dt)
        return self.read()

    def read(self) -> np.ndarray:
        """Positions as complex numbers, in body order."""
        arr = self._get_buf._float_arr
        arr.num = 0
        lib.cpSpaceEachBody(self._cp, self._get_fn, self._get)
        if self._view is None or self._view[0] != arr.arr:  # (re)allocated: a new view
            size = ffi.sizeof("cpFloat") * arr.num
            self._view = (arr.arr, np.frombuffer(ffi.buffer(arr.arr, size), dtype=np.float64).view(np.complex128))
        z = self._view[1][self._mine].copy()  # a copy: the batch buffer is reused
        if not self._identity:
            z[self._idx] = z.copy()
        return z
