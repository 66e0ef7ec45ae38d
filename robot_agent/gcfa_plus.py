"""GCFA+: GCFA with switchable mechanisms (``plus.*``, docs/gcfa_plus.md).

Within the paper's constraints (at most Q_max logged positions plus O(1) state, uploads
and assignments only in the nest, no robot-to-robot messages), each mechanism is one
switch of PlusParams; with all of them off the brain is the faithful GCFA.

* sweep: the block's cells are swept in lanes at most 2 x reach apart instead of the
  9-point spiral, so a swept cell has really been seen;
* no_give_up, sense_travel, log_cells, resume, sweep_over_fidelity, return_when_done:
  the robot's side;
* reserve_all, near_first: the server's side (central_server.server).
"""

from __future__ import annotations

import math

import numpy as np

from protocol.messages import Command, Observation, ServerReply, ServerRequest
from protocol.scenario import Scenario
from robot_agent import motion
from robot_agent.cpfa import DEPARTING, NEVER, SEARCHING
from robot_agent.gcfa import GcfaBrain

SWEEP = "sweep"
SLACK_S = 10.0  # a leg not done in 3 x its travel time + this is blocked: go on to the next
WALL_CLEARANCE_M = 0.005  # beyond the proximity range: a lane end never faces a wall in range
ARRIVAL_M = 0.01  # sweep legs end this close to their waypoint (lanes really reach their ends)
OVERSHOOT_M = 0.01  # lanes end this far beyond the cell's edge
SHIFT = 0.15  # each sweep shifts its lanes by up to this many spacings, drawn afresh


class GcfaPlusBrain(GcfaBrain):
    def __init__(self, robot_id: int, scenario: Scenario, rng: np.random.Generator, boot_id: int = 0):
        super().__init__(robot_id, scenario, rng, boot_id)
        self.m = scenario.params.plus
        reach = self.p.sensing.reach_m
        self.spacing = self.m.lane_fraction * 2 * reach
        # Lanes run past the cell's edge (the arrival tolerance stops a body short of its
        # target), and every sweep shifts them by a fresh random fraction of a spacing: a
        # point that one sweep passed just out of reach (sensing happens every 0.5 s, bodies
        # drift off the line) is not missed again by the next sweep of that cell.
        self.inset = -(ARRIVAL_M + OVERSHOOT_M)
        self.shift = 0.0
        # Waypoints stay where the wall ahead is out of the proximity range: a lane end
        # closer to a wall sets off the avoidance reflex again and again (the body is
        # turned away, drives, turns back) and drags the robot along the wall. Lanes and the
        # legs between them still reach the forage edge; only the forage corners are out of
        # reach, so a corner cell ends with a probe towards its corner (there the reflex
        # itself, as in CPFA, brings the body within reach).
        r = self.p.robot.radius_m + self.p.sensing.proximity_m + WALL_CLEARANCE_M
        self.limit = scenario.arena_m / 2 - r
        # the block in hand, O(1): the cells still to visit are self.cells (<= 9); the cell
        # being swept, its lane count, entry corner and next waypoint; where a find cut it
        self.cell: tuple[int, int] | None = None
        self.bounds: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # (u0, v0, u1, v1)
        self.lanes = 0
        self.flip = (False, False)
        self.along_y = False  # lanes run along y (the cell's one wall is east or west)
        self.corner = False  # a corner cell: a leg along the wall and a probe finish it
        self.w = 0
        self.resume_at: tuple[float, float] | None = None
        self.pos = (0.0, 0.0)
        self.aimed: tuple[float, float] | None = None
        self.deadline = NEVER

    def step(self, obs: Observation) -> Command:
        self.pos = (obs.x, obs.y)
        if obs.picked_up and (self.spiralling or self.to_block):
            self.resume_at = self.pos  # a resumed block goes on from the find
        return super().step(obs)

    def in_block(self) -> bool:
        return self.cell is not None or bool(self.cells) or bool(self.points)

    def _drop_block(self) -> None:
        self.cell, self.cells, self.points, self.resume_at = None, [], [], None

    # -- the nest ------------------------------------------------------------------
    def keeps_site(self, drawn: bool) -> bool:
        # a find in the block is followed up by the sweep, resumed from the find
        return drawn and not (self.m.resume and self.m.sweep_over_fidelity and self.resume_at is not None)

    def make_request(self, lay_at, want_waypoint: bool) -> ServerRequest:
        req = super().make_request(lay_at, want_waypoint)
        if self.m.resume and self.in_block():
            req = req._replace(want_block=False)  # it still has its block
        return req

    def _leave_nest(self, obs: Observation, reply: ServerReply | None) -> Command:
        if self.m.resume and self.in_block() and not self.follow_site and (reply is None or reply.waypoint is None):
            self.on_reply(reply)
            self.found = self.gave_up = False
            return self._resume(obs)
        if not self.m.resume:
            self._drop_block()
        return super()._leave_nest(obs, reply)  # site, pheromone or a new block first

    def depart_to_block(self, obs: Observation, block) -> Command:
        self._drop_block()
        return super().depart_to_block(obs, block)

    def _resume(self, obs: Observation) -> Command:
        self.state = DEPARTING
        self.informed = False
        self.to_block = True
        if self.resume_at is not None:
            self.target = self.resume_at
        elif self.m.sweep and self.cell is not None:
            self.target = self._waypoint()
        elif self.points:
            self.target = self.points.pop(0)
        elif not self._next_cell():
            return self._block_done(obs)
        self.resume_at = None
        return self._block_travel(obs)

    # -- travel to the block -------------------------------------------------------
    def _block_travel(self, obs: Observation) -> Command:
        if not (self.m.sense_travel or self.m.sweep):
            return super()._block_travel(obs)
        sense = self.m.sense_travel or self.p.sensing.detect_while_travelling
        tol = ARRIVAL_M if self.m.sweep else self.p.search.arrival_m
        return self._aim(obs, DEPARTING, tol, sense)

    def _departing(self, obs: Observation) -> Command:
        if not self.to_block:
            return super()._departing(obs)
        if not (obs.arrived or self._blocked(obs)):
            return self._block_travel(obs)
        if not self.m.sweep:
            return super()._departing(obs._replace(arrived=True))
        self.to_block = False
        self.state = SEARCHING
        self.spiralling = True
        self.last_search_tick = obs.tick
        if self.target != self._waypoint():  # at the point of the last find: go on from there
            self.target = self._waypoint()
            return self._search_command(obs)
        return self._advance_spiral(obs)

    # -- the sweep -----------------------------------------------------------------
    def _next_cell(self) -> bool:
        if not self.m.sweep:
            return super()._next_cell()
        while self.cells:
            ix, iy = self.cells.pop(0)
            b = motion.cell_bounds(ix, iy, self.scenario.arena_m, self.scenario.cell_m, self.half)
            if b[2] <= b[0] or b[3] <= b[1]:
                continue
            self.cell, self.w = (ix, iy), 0
            self._plan(b)
            self.target = self._waypoint()
            return True
        self.cell = None
        return False

    def _plan(self, b) -> None:
        """Lane direction and entry corner for the cell ``b``. Lanes run parallel to a
        cell's one wall, so their ends face open ground; a corner cell's lanes end on one
        wall's side, where a last leg along that wall and the probe finish it."""
        h = self.half
        east, west, north, south = b[2] >= h, b[0] <= -h, b[3] >= h, b[1] <= -h
        self.along_y = (east or west) and not (north or south)
        self.bounds = (b[1], b[0], b[3], b[2]) if self.along_y else b  # (u0, v0, u1, v1)
        u0, v0, u1, v1 = self.bounds
        self.lanes = motion.lane_count(v0, v1, self.spacing)
        self.shift = float(self.rng.uniform(-SHIFT, SHIFT))
        self.corner = (east or west) and (north or south)
        if self.corner:  # first lane on the corner's wall, the last lane's end on the other
            flip_v = north
            flip_u = east ^ 1 ^ ((self.lanes - 1) % 2)
            self.flip = (bool(flip_u), bool(flip_v))
            return
        pu, pv = (self.pos[1], self.pos[0]) if self.along_y else self.pos
        self.flip = (pu > (u0 + u1) / 2, pv > (v0 + v1) / 2)  # enter at the nearest corner

    def _legs(self) -> int:
        return 2 * self.lanes + (2 if self.corner else 0)

    def _waypoint(self) -> tuple[float, float]:
        w = self.w
        if self.corner and w == 2 * self.lanes + 1:  # the probe: the forage corner itself
            u0, v0, u1, v1 = self.bounds
            return (u1 if self._wall_high() else u0), (v1 if self.flip[1] else v0)
        if self.corner and w == 2 * self.lanes:  # along the wall back to the first lane's end
            w = 0 if bool(self.flip[0]) == self._wall_high() else 1
        u, v = motion.sweep_point(self.bounds, self.lanes, *self.flip, w, self.inset, self.shift)
        x, y = (v, u) if self.along_y else (u, v)
        lim = self.limit
        return min(max(x, -lim), lim), min(max(y, -lim), lim)

    def _wall_high(self) -> bool:
        """A corner cell's wall side across its lanes: the side where the last lane ends
        (the first lane starts on the high side when flip[0])."""
        return bool(1 ^ ((self.lanes - 1) % 2) ^ self.flip[0])

    def _searching(self, obs: Observation) -> Command:
        if not self.spiralling:
            return super()._searching(obs)
        if not self.m.sweep:
            if self.m.no_give_up and self.at_gate(obs.tick, self.search_gate):
                self.on_search_gate(obs)
                return self._advance_spiral(obs) if obs.arrived else self._search_command(obs)
            return super()._searching(obs)
        if self.at_gate(obs.tick, self.search_gate):
            if self.m.log_cells:
                self.last_search_tick = obs.tick  # the swept cells are logged instead
            else:
                self.on_search_gate(obs)
            if not self.m.no_give_up and self._gives_up(obs):
                self.gave_up = True
                self.spiralling = False
                self._drop_block()
                return self._return(obs)
        if obs.arrived or self._blocked(obs):
            return self._advance_spiral(obs)
        return self._search_command(obs)

    def _advance_spiral(self, obs: Observation) -> Command:
        if not self.m.sweep:
            if self.points or self.cells or not self.m.return_when_done:
                return super()._advance_spiral(obs)
            return self._block_done(obs)
        self.w += 1
        if self.w < self._legs():
            self.target = self._waypoint()
            return self._search_command(obs)
        if self.m.log_cells:  # the cell is swept: its centre tells the server so
            u, v = (self.bounds[0] + self.bounds[2]) / 2, (self.bounds[1] + self.bounds[3]) / 2
            self.queue.append(*((v, u) if self.along_y else (u, v)))  # bounds are (u, v)
        if self._next_cell():
            return self._search_command(obs)
        return self._block_done(obs)

    def _block_done(self, obs: Observation) -> Command:
        self.spiralling = False
        self._drop_block()
        if self.m.return_when_done:
            return self._return(obs)
        self.informed = False
        self.walk_heading = obs.heading
        return self._walk(obs)

    def _search_command(self, obs: Observation, tolerance: float | None = None) -> Command:
        if self.spiralling and self.m.sweep:  # lanes end where they should: no cut corners
            return self._aim(obs, self.state_name(), ARRIVAL_M, True)
        return super()._search_command(obs, tolerance)

    # -- legs with a deadline --------------------------------------------------------
    def _aim(self, obs: Observation, state: str, tolerance: float, sense: bool) -> Command:
        """Head for self.target, woken at every search gate while sensing; a new leg gets
        a deadline so that a blocked waypoint cannot hold the robot for ever."""
        if self.target != self.aimed:
            self.aimed = self.target
            dist = math.hypot(self.target[0] - obs.x, self.target[1] - obs.y)
            limit_s = 3 * (dist / self.p.robot.speed_mps + math.pi / self.p.robot.turn_rate_rps)
            self.deadline = obs.tick + round((limit_s + SLACK_S) / self.p.world.tick_s)
        wake = self.next_gate(obs.tick, self.search_gate) if sense else self.deadline
        return self._command(obs, state, self.target, min(wake, self.deadline), tolerance, sense)

    def _blocked(self, obs: Observation) -> bool:
        return self.aimed == self.target and obs.tick >= self.deadline

    def state_name(self) -> str:
        if self.spiralling and self.m.sweep:
            return SWEEP
        return super().state_name()
