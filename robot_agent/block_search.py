"""GCFA's grid-guided search, a part its brain is built with: the server's block, its
cells in the fixed counter-clockwise order, each searched by the cell search
(robot_agent/cell_search.py), then the brain's random walk.

The part holds the block's state; the brain (robot_agent/cpfa.py) hands it the wakes
that concern the block (``departing`` while on the way to it, ``searching`` while in it)
and it answers with the brain's own moves (``walk``, ``go_home``, ``search_command``,
``command``), so that every draw comes from the brain's one stream in one order.
GCFA+'s switches (``brain.m``) choose among its mechanisms: resume, sense_travel,
log_cells, no_give_up, return_when_done, and the lane sweep as the cell search.
"""

from __future__ import annotations

import math

from forage_api import NEVER, Command, Observation, ServerReply
from robot_agent import motion
from robot_agent.cell_search import ARRIVAL_M, Lanes, Spiral

DEPARTING, SEARCHING = "departing", "searching"
TO_BLOCK = "to_block"  # the state it reports on the way to the block: departing, to be told apart
SLACK_S = 10.0  # a leg not done in 3 x its travel time + this is blocked: go on to the next


class BlockSearch:
    def __init__(self, brain):
        self.b = brain
        self.m = brain.m  # GCFA+'s switches (all off for GCFA)
        self.grid_n = brain.scenario.grid_n
        self.search = Lanes(brain) if self.m.sweep else Spiral(brain)  # how it searches a cell
        self.cells: list[tuple[int, int]] = []  # the block's cells still to visit (<= 9)
        self.to_block = False  # on the way to the block (or back to it)
        self.searching = False  # searching the block
        self.pos = (0.0, 0.0)
        self.resume_at: tuple[float, float] | None = None  # where a find cut the block's search
        self.aimed: tuple[float, float] | None = None  # a leg with a deadline: its target
        self.deadline = NEVER

    def see(self, obs: Observation) -> None:
        self.pos = (obs.x, obs.y)
        if obs.picked_up and (self.searching or self.to_block):
            self.resume_at = self.pos  # a resumed block goes on from the find

    def holding(self) -> bool:
        """A block still in hand: a cell being searched or cells left."""
        return self.search.busy() or bool(self.cells)

    def drop(self) -> None:
        self.search.clear()
        self.cells, self.resume_at = [], None

    # -- the nest ----------------------------------------------------------------
    def overrides_site(self) -> bool:
        """sweep_over_fidelity: a find in the block is followed up by the block's search,
        resumed from the find, not by site fidelity."""
        return self.m.resume and self.m.sweep_over_fidelity and self.resume_at is not None

    def keeps_block(self) -> bool:
        """resume: it still has its block, so it asks for none."""
        return self.m.resume and self.holding()

    def leave(self, obs: Observation, reply: ServerReply | None, follow_site: bool) -> Command | None:
        """Leaving the nest: back to the block in hand (resume) when nothing else is
        followed, or None (the brain's own choice, a new block among them)."""
        self.to_block = self.searching = False
        if self.m.resume and self.holding() and not follow_site and (reply is None or reply.waypoint is None):
            return self._resume(obs)
        if not self.m.resume:
            self.drop()
        return None

    def _resume(self, obs: Observation) -> Command:
        b = self.b
        b.state, b.informed, self.to_block = DEPARTING, False, True
        if self.resume_at is not None:
            b.target = self.resume_at
        elif self.search.busy():
            b.target = self.search.resume()
        elif not self._next_cell():
            return self._done(obs)
        self.resume_at = None
        return self._travel(obs)

    def depart(self, obs: Observation, block) -> Command:
        """To the server's block: its cells in order, the first cell's search planned."""
        self.drop()
        self.cells = motion.block_order(tuple(block), self.b.p.gcfa.block_cells, self.grid_n)
        self._next_cell()
        b = self.b
        b.state, b.informed, self.to_block = DEPARTING, False, True
        return self._travel(obs)

    # -- on the way ----------------------------------------------------------------
    def _next_cell(self) -> bool:
        b = self.b
        while self.cells:
            ix, iy = self.cells.pop(0)
            bounds = motion.cell_bounds(ix, iy, b.scenario.arena_m, b.scenario.cell_m, b.half)
            if bounds[2] <= bounds[0] or bounds[3] <= bounds[1]:
                continue
            b.target = self.search.start(bounds, self.pos)
            return True
        if self.m.sweep:
            self.search.clear()
        return False

    def _travel(self, obs: Observation) -> Command:
        b, p = self.b, self.b.p
        if not (self.m.sense_travel or self.m.sweep):
            sense = p.sensing.detect_while_travelling
            wake = b.next_gate(obs.tick, b.search_gate) if sense else NEVER
            return b.command(obs, TO_BLOCK, b.target, wake, p.search.arrival_m, sense)
        sense = self.m.sense_travel or p.sensing.detect_while_travelling
        tol = ARRIVAL_M if self.m.sweep else p.search.arrival_m
        return self.aim(obs, TO_BLOCK, tol, sense)

    def departing(self, obs: Observation) -> Command:
        """A wake on the way to the block."""
        b = self.b
        if not (obs.arrived or self._blocked(obs)):
            return self._travel(obs)
        self.to_block = False
        b.state = SEARCHING
        self.searching = True
        b.log.count_from(obs.tick)
        if not self.m.sweep:  # at the first spiral point: the spiral is searching
            b.walk_heading = obs.heading
            return self._next(obs)
        waypoint = self.search.resume()
        if b.target != waypoint:  # at the point of the last find: go on from there
            b.target = waypoint
            return b.search_command(obs)
        return self._next(obs)

    # -- in the block ----------------------------------------------------------------
    def searching_wake(self, obs: Observation) -> Command:
        """A wake while searching the block."""
        b = self.b
        gate = b.at_gate(obs.tick, b.search_gate)
        if not self.m.sweep:
            if gate:
                b.log.searched(obs.tick, obs.x, obs.y)
                if not self.m.no_give_up and b.p.gcfa.spiral_give_up and b.gives_up(obs):
                    b.gave_up = True
                    self.searching = False
                    return b.go_home(obs)
            return self._next(obs) if obs.arrived else b.search_command(obs)
        if gate:
            if self.m.log_cells:
                b.log.count_from(obs.tick)  # the swept cells are logged instead
            else:
                b.log.searched(obs.tick, obs.x, obs.y)
            if not self.m.no_give_up and b.gives_up(obs):
                b.gave_up = True
                self.searching = False
                self.drop()
                return b.go_home(obs)
        if obs.arrived or self._blocked(obs):
            return self._next(obs)
        return b.search_command(obs)

    def _next(self, obs: Observation) -> Command:
        b = self.b
        if not self.m.sweep:
            if self.m.return_when_done and not (self.search.busy() or self.cells):
                return self._done(obs)
            if self.search.busy():
                b.target = self.search.next()
            elif not self._next_cell():  # after the 81st point: the uninformed walk
                self.searching = False
                b.informed = False
                b.walk_heading = obs.heading
                return b.walk(obs)
            return b.search_command(obs)
        waypoint = self.search.next()
        if waypoint is not None:
            b.target = waypoint
            return b.search_command(obs)
        if self.m.log_cells:  # the cell is swept: its centre tells the server so
            b.log.queue.append(*self.search.sweep.centre())
        if self._next_cell():
            return b.search_command(obs)
        return self._done(obs)

    def _done(self, obs: Observation) -> Command:
        b = self.b
        self.searching = False
        self.drop()
        if self.m.return_when_done:
            return b.go_home(obs)
        b.informed = False
        b.walk_heading = obs.heading
        return b.walk(obs)

    def sweeping(self) -> bool:
        """Sweep legs end where they should: no cut corners."""
        return self.searching and self.m.sweep

    def state(self) -> str:
        return self.search.state if self.searching else SEARCHING

    # -- legs with a deadline --------------------------------------------------------
    def aim(self, obs: Observation, state: str, tolerance: float, sense: bool) -> Command:
        """Head for the brain's target, woken at every search gate while sensing; a new
        leg gets a deadline so that a blocked waypoint cannot hold the robot for ever."""
        b, p = self.b, self.b.p
        if b.target != self.aimed:
            self.aimed = b.target
            dist = math.hypot(b.target[0] - obs.x, b.target[1] - obs.y)
            limit_s = 3 * (dist / p.robot.speed_mps + math.pi / p.robot.turn_rate_rps)
            self.deadline = obs.tick + round((limit_s + SLACK_S) / p.world.tick_s)
        wake = b.next_gate(obs.tick, b.search_gate) if sense else self.deadline
        return b.command(obs, state, b.target, min(wake, self.deadline), tolerance, sense)

    def _blocked(self, obs: Observation) -> bool:
        return self.aimed == self.b.target and obs.tick >= self.deadline
