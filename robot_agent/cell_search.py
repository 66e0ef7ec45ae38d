"""How a GCFA brain searches one cell of its block: a part it is built from.

``Spiral`` is GCFA's (the reference): a uniformly random point of the cell, then the
9-point spiral around it. ``Lanes`` is GCFA+'s sweep (``plus.sweep``): lanes at most
2 x reach apart across the cell (robot_agent/lane_sweep.py), so a swept cell has
really been seen. Each plans a cell (``start``: its first waypoint, drawn from the
brain's stream), hands out the next waypoint (``next``), says where a search cut
short goes on (``resume``) and whether it has a cell in hand (``busy``).
"""

from __future__ import annotations

from robot_agent import motion
from robot_agent.lane_sweep import LaneSweep

Point = tuple[float, float]

SPIRAL, SWEEP = "spiral", "sweep"
WALL_CLEARANCE_M = 0.005  # beyond the proximity range: a lane end never faces a wall in range
ARRIVAL_M = 0.01  # sweep legs end this close to their waypoint (lanes really reach their ends)
OVERSHOOT_M = 0.01  # lanes end this far beyond the cell's edge
SHIFT = 0.15  # each sweep shifts its lanes by up to this many spacings, drawn afresh


class Spiral:
    state = SPIRAL

    def __init__(self, brain):
        self.rng, self.half = brain.rng, brain.half
        self.radius = brain.p.gcfa.spiral_radius_m
        self.points: list[Point] = []  # this cell's spiral points still to visit (<= 9)

    def start(self, bounds, pos: Point) -> Point:
        x0, y0, x1, y1 = bounds
        cx, cy = float(self.rng.uniform(x0, x1)), float(self.rng.uniform(y0, y1))
        self.points = motion.spiral_points(cx, cy, self.radius, self.half)
        return self.points.pop(0)

    def next(self) -> Point | None:
        return self.points.pop(0) if self.points else None

    def resume(self) -> Point:
        """Where a search cut short goes on: the spiral's next point."""
        return self.points.pop(0)

    def busy(self) -> bool:
        return bool(self.points)

    def clear(self) -> None:
        self.points = []


class Lanes:
    state = SWEEP

    def __init__(self, brain):
        p = brain.p
        self.rng, self.half = brain.rng, brain.half
        self.spacing = brain.m.lane_fraction * 2 * p.sensing.reach_m
        # Lanes run past the cell's edge: the arrival tolerance stops a body short of its
        # target (robot_agent/lane_sweep.py)
        self.inset = -(ARRIVAL_M + OVERSHOOT_M)
        # Waypoints stay where the wall ahead is out of the proximity range: a lane end
        # closer to a wall sets off the avoidance reflex again and again (the body is
        # turned away, drives, turns back) and drags the robot along the wall. Lanes and the
        # legs between them still reach the forage edge; only the forage corners are out of
        # reach, so a corner cell ends with a probe towards its corner (there the reflex
        # itself, as in CPFA, brings the body within reach).
        r = p.robot.radius_m + p.sensing.proximity_m + WALL_CLEARANCE_M
        self.limit = brain.scenario.arena_m / 2 - r
        self.sweep: LaneSweep | None = None  # the sweep of the cell in hand

    def start(self, bounds, pos: Point) -> Point:
        shift = float(self.rng.uniform(-SHIFT, SHIFT))
        self.sweep = LaneSweep.plan(bounds, self.half, self.spacing, pos, shift, self.inset, self.limit)
        return self.sweep.waypoint()

    def next(self) -> Point | None:
        return self.sweep.waypoint() if self.sweep.advance() else None

    def resume(self) -> Point:
        """Where a search cut short goes on: the end of the leg it was on."""
        return self.sweep.waypoint()

    def busy(self) -> bool:
        return self.sweep is not None

    def clear(self) -> None:
        self.sweep = None
