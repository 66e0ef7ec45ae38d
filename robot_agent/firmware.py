"""The body firmware: turn-then-drive to a set-point, reflexive avoidance, arrival.

It runs every tick inside the world for all bodies at once (numpy arrays, one
row a body), so the per-tick cost does not grow with Python calls per robot.
Avoidance (ALGORITHMS.md): an obstacle within the proximity range at a bearing
within +-``avoid.bearing_deg`` of the heading makes the body turn away until
the obstacle lies square to its side (decided: a turn of pi/2 - |bearing|),
then drive straight for a random ``avoid.drive_min_s``..``drive_max_s``.
"""

from __future__ import annotations

import math

import numpy as np

from protocol.scenario import Params

TWO_PI = 2 * math.pi


def wrap(a):
    """Wrap angles to [-pi, pi)."""
    return (a + math.pi) % TWO_PI - math.pi


class Firmware:
    def __init__(self, n: int, params: Params, rng: np.random.Generator):
        self.p = params
        self.rng = rng
        self.dt = params.world.tick_s
        self.target = np.zeros((n, 2))
        self.has_target = np.zeros(n, dtype=bool)
        self.tolerance = np.full(n, params.robot.arrival_m)
        self.avoid_until = np.full(n, -1, dtype=np.int64)  # tick the manoeuvre ends
        self.avoid_heading = np.zeros(n)
        self._bearing_limit = math.radians(params.avoid.bearing_deg)

    def set_point(self, i: int, target, tolerance: float) -> None:
        if target is None:
            self.has_target[i] = False
        else:
            self.target[i] = target
            self.has_target[i] = True
            self.tolerance[i] = tolerance

    def halt(self, i: int) -> None:
        self.has_target[i] = False
        self.avoid_until[i] = -1

    def step(self, tick: int, x, y, heading, obstacle_bearing):
        """Return (speed, turn, arrived) for this tick.

        ``obstacle_bearing`` holds the nearest obstacle's bearing relative to the
        heading, or NaN where none is within range. ``arrived`` marks bodies that
        reached their set-point now; their set-point is cleared.
        """
        p = self.p.robot
        dx = self.target[:, 0] - x
        dy = self.target[:, 1] - y
        dist = np.hypot(dx, dy)
        # a tolerance of 0 means "drive through": arrive only when practically on it
        arrived = self.has_target & (dist <= np.maximum(self.tolerance, 1e-3))
        self.has_target &= ~arrived
        moving = self.has_target

        avoiding = moving & (self.avoid_until >= tick)
        trigger = (moving & ~avoiding & ~np.isnan(obstacle_bearing)
                   & (np.abs(np.nan_to_num(obstacle_bearing, nan=9.0)) <= self._bearing_limit))
        if trigger.any():
            for i in np.flatnonzero(trigger):  # in body order, for one deterministic rng stream
                b = float(obstacle_bearing[i])
                turn = -math.copysign(math.pi / 2 - abs(b), b if b != 0 else 1.0)
                self.avoid_heading[i] = wrap(heading[i] + turn)
                turn_ticks = math.ceil(abs(turn) / p.turn_rate_rps / self.dt)
                drive_s = self.rng.uniform(self.p.avoid.drive_min_s, self.p.avoid.drive_max_s)
                self.avoid_until[i] = tick + turn_ticks + round(drive_s / self.dt)
            avoiding = avoiding | trigger

        desired = np.where(avoiding, self.avoid_heading, np.arctan2(dy, dx))
        err = wrap(desired - heading)
        max_turn = p.turn_rate_rps
        turn = np.clip(err / self.dt, -max_turn, max_turn)
        aligned = np.abs(err) <= p.turn_tolerance_rad
        # never overshoot the set-point within one tick
        speed = np.where(avoiding, p.speed_mps, np.minimum(p.speed_mps, dist / self.dt))
        speed = np.where(aligned & moving, speed, 0.0)
        turn = np.where(moving, turn, 0.0)
        return speed, turn, arrived
