"""The body firmware: turn-then-drive to a set-point, reflexive avoidance, arrival.

It runs every tick inside the world for all bodies at once (numpy arrays, one
entry a body; positions are complex x + iy), so the per-tick cost does not
grow with Python calls per robot. Avoidance (docs/model.md): an obstacle
within the proximity range at a bearing within +-``avoid.bearing_deg`` of the
heading makes the body turn away until the obstacle lies square to its side
(decided: a turn of pi/2 - |bearing|), then drive straight for a random
``avoid.drive_min_s``..``drive_max_s``.
"""

from __future__ import annotations

import math

import numpy as np

from protocol.geometry import wrap
from protocol.scenario import Params
from world import kernels


class Firmware:
    def __init__(self, n: int, params: Params, rng: np.random.Generator):
        self.p = params
        self.rng = rng
        self.dt = params.world.tick_s
        self.target = np.zeros(n, dtype=np.complex128)
        self.has_target = np.zeros(n, dtype=bool)
        self._tol = np.full(n, params.robot.arrival_m)
        self.avoid_until = np.full(n, -1, dtype=np.int64)  # tick the manoeuvre ends
        self.avoid_heading = np.zeros(n)
        self._avoid_last = -1  # the latest manoeuvre end ever set
        self._bearing_limit = math.radians(params.avoid.bearing_deg)
        self._dz = np.zeros(n, dtype=np.complex128)  # each body's offset to its set-point, this tick
        self._dist = np.zeros(n)

    def set_point(self, i: int, target, tolerance: float, at: complex = 0j, stop: bool = False) -> None:
        """A new set-point (None: stop where you are). ``at`` and ``stop`` are for the argos
        body (world.argos_body); this firmware needs neither."""
        if target is None:
            self.has_target[i] = False
        else:
            self.target[i] = complex(target[0], target[1])
            self.has_target[i] = True
            self._tol[i] = max(tolerance, 1e-3)  # 0 = drive through: arrive only when on it

    def halt(self, i: int) -> None:
        self.has_target[i] = False
        self.avoid_until[i] = -1

    def step(self, tick: int, z, heading, obstacles: dict[int, float]):
        """Return (speed, turn, arrived) for this tick: ``arrive`` then ``steer``."""
        arrived = self.arrive(z)
        return (*self.steer(tick, heading, obstacles), arrived)

    def arrive(self, z) -> np.ndarray:
        """Mark the bodies that reached their set-point now, and clear it."""
        arrived = np.empty(len(z), dtype=bool)
        kernels.arrive(self.target, z, self.has_target, self._tol, self._dz, self._dist, arrived)
        return arrived

    def ready_to_avoid(self, tick: int) -> np.ndarray:
        """The bodies a newly sensed obstacle can set off (moving, not already avoiding)."""
        return kernels.ready(self.has_target, self.avoid_until, tick, np.empty(len(self.has_target), dtype=bool))

    def steer(self, tick: int, heading, obstacles: dict[int, float]):
        """(speed, turn) for this tick, after ``arrive``.

        ``obstacles`` maps a body to the bearing (relative to its heading) of the
        nearest obstacle in range.
        """
        p = self.p.robot
        moving = self.has_target
        for i, b in obstacles.items():  # in body order, for one deterministic rng stream
            if moving[i] and self.avoid_until[i] < tick and abs(b) <= self._bearing_limit:
                turn = -math.copysign(math.pi / 2 - abs(b), b if b != 0 else 1.0)
                self.avoid_heading[i] = wrap(heading[i] + turn)
                turn_ticks = math.ceil(abs(turn) / p.turn_rate_rps / self.dt)
                drive_s = self.rng.uniform(self.p.avoid.drive_min_s, self.p.avoid.drive_max_s)
                end = tick + turn_ticks + round(drive_s / self.dt)
                self.avoid_until[i] = end
                self._avoid_last = max(self._avoid_last, end)
        # libm's atan2 (kernels.steer), not np.arctan2: numpy's AVX-512 arctan2 differs from
        # libm's in the last bits, and a record must not depend on the machine's instruction set
        speed, turn = np.empty(len(heading)), np.empty(len(heading))
        any_avoiding = self._avoid_last >= tick  # (an upper bound of avoid_until: halt lowers it)
        kernels.steer(
            self._dz,
            self._dist,
            heading,
            moving,
            self.avoid_until,
            self.avoid_heading,
            tick,
            any_avoiding,
            self.dt,
            p.speed_mps,
            p.turn_rate_rps,
            p.turn_tolerance_rad,
            speed,
            turn,
        )
        return speed, turn
