"""The GCFA+ lane sweep of one cell, as a pure planner: a cell in, waypoints out.

Lanes run at most ``spacing`` (2 x the pick-up reach, times the lane fraction)
apart, so a swept cell has really been seen, unlike the 9-point spiral's
0.5 m spacing. Lanes run parallel to a cell's one wall, so their ends face open
ground; they are entered from the corner nearest the robot, run ``inset``
beyond the cell's edge (< 0) and are shifted across by ``shift`` spacings, a
fresh draw each sweep, so that what one sweep passed just out of reach the
next does not miss again. Every waypoint stays within ``limit`` of the centre,
out of the proximity range of a wall; a corner cell ends with a leg along the
wall and a probe towards the forage corner itself, where the avoidance reflex
brings the body within reach.
"""

from __future__ import annotations

from dataclasses import dataclass

from robot_agent import motion

Point = tuple[float, float]


@dataclass
class LaneSweep:
    bounds: tuple[float, float, float, float]  # (u0, v0, u1, v1): lanes run along u
    along_y: bool  # u is y (the cell's one wall is east or west)
    lanes: int
    flip: tuple[bool, bool]  # the entry corner, across u and v
    corner: bool  # a corner cell: a leg along the wall and a probe finish it
    inset: float
    shift: float
    limit: float
    leg: int = 0  # the waypoint being headed for

    @classmethod
    def plan(
        cls,
        cell: tuple[float, float, float, float],
        half: float,
        spacing: float,
        pos: Point,
        shift: float,
        inset: float,
        limit: float,
    ) -> LaneSweep:
        """The sweep of ``cell`` (x0, y0, x1, y1), clipped to the forage range ``half``,
        for a robot coming from ``pos``."""
        east, west, north, south = cell[2] >= half, cell[0] <= -half, cell[3] >= half, cell[1] <= -half
        along_y = (east or west) and not (north or south)
        bounds = (cell[1], cell[0], cell[3], cell[2]) if along_y else cell
        u0, v0, u1, v1 = bounds
        lanes = motion.lane_count(v0, v1, spacing)
        corner = (east or west) and (north or south)
        if corner:  # first lane on the corner's wall, the last lane's end on the other
            flip = (bool(east ^ 1 ^ ((lanes - 1) % 2)), bool(north))
        else:  # enter at the nearest corner
            pu, pv = (pos[1], pos[0]) if along_y else pos
            flip = (pu > (u0 + u1) / 2, pv > (v0 + v1) / 2)
        return cls(bounds, along_y, lanes, flip, corner, inset, shift, limit)

    @property
    def legs(self) -> int:
        return 2 * self.lanes + (2 if self.corner else 0)

    def waypoint(self) -> Point:
        """Where the current leg ends."""
        w = self.leg
        if self.corner and w == 2 * self.lanes + 1:  # the probe: the forage corner itself
            u0, v0, u1, v1 = self.bounds
            return self._xy((u1 if self._wall_high() else u0), (v1 if self.flip[1] else v0), clip=False)
        if self.corner and w == 2 * self.lanes:  # along the wall back to the first lane's end
            w = 0 if self.flip[0] == self._wall_high() else 1
        u, v = motion.sweep_point(self.bounds, self.lanes, *self.flip, w, self.inset, self.shift)
        return self._xy(u, v)

    def advance(self) -> bool:
        """On to the next leg; False once the cell is swept."""
        self.leg += 1
        return self.leg < self.legs

    def centre(self) -> Point:
        u0, v0, u1, v1 = self.bounds
        return self._xy((u0 + u1) / 2, (v0 + v1) / 2, clip=False)

    def _xy(self, u: float, v: float, clip: bool = True) -> Point:
        x, y = (v, u) if self.along_y else (u, v)
        if not clip:
            return x, y
        lim = self.limit
        return min(max(x, -lim), lim), min(max(y, -lim), lim)

    def _wall_high(self) -> bool:
        """A corner cell's wall side across its lanes: the side where the last lane ends
        (the first lane starts on the high side when flip[0])."""
        return bool(1 ^ ((self.lanes - 1) % 2) ^ self.flip[0])
