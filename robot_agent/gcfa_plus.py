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

from forage_api import NEVER, Command, Observation, ServerReply, ServerRequest, Setup
from robot_agent import motion
from robot_agent.cpfa import DEPARTING, SEARCHING
from robot_agent.gcfa import GcfaBrain
from robot_agent.lane_sweep import LaneSweep

SWEEP = "sweep"
SLACK_S = 10.0  # a leg not done in 3 x its travel time + this is blocked: go on to the next
WALL_CLEARANCE_M = 0.005  # beyond the proximity range: a lane end never faces a wall in range
ARRIVAL_M = 0.01  # sweep legs end this close to their waypoint (lanes really reach their ends)
OVERSHOOT_M = 0.01  # lanes end this far beyond the cell's edge
SHIFT = 0.15  # each sweep shifts its lanes by up to this many spacings, drawn afresh


class GcfaPlusBrain(GcfaBrain):
    def __init__(self, setup: Setup):
        super().__init__(setup)
        self.m = setup.scenario.params.plus
        reach = self.p.sensing.reach_m
        self.spacing = self.m.lane_fraction * 2 * reach
        # Lanes run past the cell's edge: the arrival tolerance stops a body short of its
        # target (robot_agent/lane_sweep.py)
        self.inset = -(ARRIVAL_M + OVERSHOOT_M)
        # Waypoints stay where the wall ahead is out of the proximity range: a lane end
        # closer to a wall sets off the avoidance reflex again and again (the body is
        # turned away, drives, turns back) and drags the robot along the wall. Lanes and the
        # legs between them still reach the forage edge; only the forage corners are out of
        # reach, so a corner cell ends with a probe towards its corner (there the reflex
        # itself, as in CPFA, brings the body within reach).
        r = self.p.robot.radius_m + self.p.sensing.proximity_m + WALL_CLEARANCE_M
        self.limit = self.scenario.arena_m / 2 - r
        # the block in hand, O(1): the cells still to visit are self.cells (<= 9); the
        # sweep of the cell in hand; where a find cut it
        self.sweep: LaneSweep | None = None
        self.resume_at: tuple[float, float] | None = None
        self.pos = (0.0, 0.0)
        self.aimed: tuple[float, float] | None = None
        self.deadline = NEVER

    def step(self, obs: Observation) -> Command:
        self.pos = (obs.x, obs.y)
        if obs.picked_up and (self.searching_block or self.to_block):
            self.resume_at = self.pos  # a resumed block goes on from the find
        return super().step(obs)

    def in_block(self) -> bool:
        return self.sweep is not None or bool(self.cells) or bool(self.points)

    def _drop_block(self) -> None:
        self.sweep, self.cells, self.points, self.resume_at = None, [], [], None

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
        elif self.m.sweep and self.sweep is not None:
            self.target = self.sweep.waypoint()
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
        self.searching_block = True
        self.last_search_tick = obs.tick
        if self.target != self.sweep.waypoint():  # at the point of the last find: go on from there
            self.target = self.sweep.waypoint()
            return self._search_command(obs)
        return self._next_in_block(obs)

    # -- the sweep -----------------------------------------------------------------
    def _next_cell(self) -> bool:
        if not self.m.sweep:
            return super()._next_cell()
        while self.cells:
            ix, iy = self.cells.pop(0)
            b = motion.cell_bounds(ix, iy, self.scenario.arena_m, self.scenario.cell_m, self.half)
            if b[2] <= b[0] or b[3] <= b[1]:
                continue
            shift = float(self.rng.uniform(-SHIFT, SHIFT))
            self.sweep = LaneSweep.plan(b, self.half, self.spacing, self.pos, shift, self.inset, self.limit)
            self.target = self.sweep.waypoint()
            return True
        self.sweep = None
        return False

    def _searching(self, obs: Observation) -> Command:
        if not self.searching_block:
            return super()._searching(obs)
        if not self.m.sweep:
            if self.m.no_give_up and self.at_gate(obs.tick, self.search_gate):
                self.on_search_gate(obs)
                return self._next_in_block(obs) if obs.arrived else self._search_command(obs)
            return super()._searching(obs)
        if self.at_gate(obs.tick, self.search_gate):
            if self.m.log_cells:
                self.last_search_tick = obs.tick  # the swept cells are logged instead
            else:
                self.on_search_gate(obs)
            if not self.m.no_give_up and self._gives_up(obs):
                self.gave_up = True
                self.searching_block = False
                self._drop_block()
                return self._return(obs)
        if obs.arrived or self._blocked(obs):
            return self._next_in_block(obs)
        return self._search_command(obs)

    def _next_in_block(self, obs: Observation) -> Command:
        if not self.m.sweep:
            if self.points or self.cells or not self.m.return_when_done:
                return super()._next_in_block(obs)
            return self._block_done(obs)
        if self.sweep.advance():
            self.target = self.sweep.waypoint()
            return self._search_command(obs)
        if self.m.log_cells:  # the cell is swept: its centre tells the server so
            self.queue.append(*self.sweep.centre())
        if self._next_cell():
            return self._search_command(obs)
        return self._block_done(obs)

    def _block_done(self, obs: Observation) -> Command:
        self.searching_block = False
        self._drop_block()
        if self.m.return_when_done:
            return self._return(obs)
        self.informed = False
        self.walk_heading = obs.heading
        return self._walk(obs)

    def _search_command(self, obs: Observation, tolerance: float | None = None) -> Command:
        if self.searching_block and self.m.sweep:  # lanes end where they should: no cut corners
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
        if self.searching_block and self.m.sweep:
            return SWEEP
        return super().state_name()
