"""Differential-drive disc bodies in a walled square arena, stepped by pymunk.

Bodies are velocity-controlled: each tick the firmware's forward speed and turn
rate are written for all bodies in one batch call, pymunk resolves contacts
with walls and other bodies, and the poses are read back in one batch call.
"""

from __future__ import annotations

import numpy as np
import pymunk
import pymunk.batch as batch

WALL_RADIUS_M = 0.01  # thin wall segments
COLLISION_SLOP_M = 0.0005  # pymunk's default (0.1) assumes pixels; we work in metres
SOLVER_ITERATIONS = 10


class Physics:
    def __init__(self, side: float, radius: float, starts: np.ndarray, headings: np.ndarray):
        self.space = pymunk.Space()
        self.space.collision_slop = COLLISION_SLOP_M
        self.space.iterations = SOLVER_ITERATIONS
        h = side / 2
        corners = [(-h, -h), (h, -h), (h, h), (-h, h)]
        for a, b in zip(corners, corners[1:] + corners[:1]):
            wall = pymunk.Segment(self.space.static_body, a, b, WALL_RADIUS_M)
            wall.friction = 0.0
            self.space.add(wall)
        self.bodies = []
        for (x, y), th in zip(starts, headings):
            body = pymunk.Body(1.0, float("inf"))  # infinite moment: contacts never spin a body
            body.position = (float(x), float(y))
            body.angle = float(th)
            disc = pymunk.Circle(body, radius)
            disc.friction = 0.0
            self.space.add(body, disc)
            self.bodies.append(body)
        self.n = len(self.bodies)
        self._set_fields = batch.BodyFields.VELOCITY | batch.BodyFields.ANGULAR_VELOCITY
        self._get_fields = batch.BodyFields.ANGLE | batch.BodyFields.POSITION
        self._order = self._native_order()
        self._mine = self._order >= 0
        self._idx = self._order[self._mine]
        self._set_arr = np.zeros(len(self._order) * 3)  # the static body's row stays zero
        self._set_buf = batch.Buffer()
        self._set_buf.set_float_buf(self._set_arr)
        self._get_buf = batch.Buffer()

    def _native_order(self) -> np.ndarray:
        """pymunk's batch records as indices into self.bodies; -1 marks the static body
        (the walls), which the batch includes too."""
        buf = batch.Buffer()
        batch.get_space_bodies(self.space, batch.BodyFields.BODY_ID, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.int64)
        by_id = {b.id: i for i, b in enumerate(self.bodies)}
        return np.array([by_id.get(int(k), -1) for k in ids])

    def step(self, speed: np.ndarray, turn: np.ndarray, heading: np.ndarray, dt: float):
        """Drive every body at ``speed`` along its heading and turn at ``turn``; step dt.

        Returns (x, y, heading) arrays in body order.
        """
        o, m = self._idx, self._mine
        arr = self._set_arr.reshape(-1, 3)
        arr[m, 0] = speed[o] * np.cos(heading[o])
        arr[m, 1] = speed[o] * np.sin(heading[o])
        arr[m, 2] = turn[o]
        batch.set_space_bodies(self.space, self._set_fields, self._set_buf)
        self.space.step(dt)
        return self.read()

    def read(self):
        self._get_buf.clear()
        batch.get_space_bodies(self.space, self._get_fields, self._get_buf)
        raw = np.frombuffer(self._get_buf.float_buf(), dtype=np.float64).reshape(-1, 3)
        out = np.empty((self.n, 3))
        out[self._idx] = raw[self._mine]
        return out[:, 1].copy(), out[:, 2].copy(), out[:, 0].copy()
