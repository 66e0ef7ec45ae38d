"""The Grid-based Complete Foraging Algorithm brain: CPFA plus the visitation grid, built
from its parts, with GCFA+'s mechanisms (docs/gcfa_plus.md) among them.

GCFA adds to CPFA the bounded visit queue (one position every 25 s of searching, at most
Q_max), the frozen upload batch (resent unchanged until acknowledged), and the
grid-guided search: the server's least-visited block, its cells in the fixed
counter-clockwise order, each searched by the brain's cell search, then the random walk.

What it is built from: its cell search (robot_agent/cell_search.py: GCFA's spiral, or
GCFA+'s lane sweep with ``plus.sweep``) and GCFA+'s robot-side switches, all off for
GCFA (``algorithm = "gcfa_plus"`` reads them from ``plus.*``): no_give_up,
sense_travel, log_cells, resume, sweep_over_fidelity, return_when_done. GCFA+'s server
side (reserve_all, near_first) is the gcfa_plus server strategy's. Within the paper's
constraints either way: at most Q_max logged positions plus O(1) state, uploads and
assignments only in the nest, no robot-to-robot messages.
"""

from __future__ import annotations

import dataclasses
import math

from forage_api import NEVER, Command, Observation, ServerReply, ServerRequest, Setup
from protocol.scenario import PlusParams
from robot_agent import motion
from robot_agent.cell_search import ARRIVAL_M, Lanes, Spiral
from robot_agent.cpfa import DEPARTING, SEARCHING, CpfaBrain
from robot_agent.visit_queue import VisitQueue

SLACK_S = 10.0  # a leg not done in 3 x its travel time + this is blocked: go on to the next
# GCFA: every switch of GCFA+ off
FAITHFUL = dataclasses.replace(
    PlusParams(), **{f.name: False for f in dataclasses.fields(PlusParams) if isinstance(f.default, bool)}
)


class GcfaBrain(CpfaBrain):
    uses_grid = True

    def __init__(self, setup: Setup):
        super().__init__(setup)
        scenario = setup.scenario
        g = self.p.gcfa
        self.m = scenario.plus or FAITHFUL  # GCFA+'s switches
        self.queue = VisitQueue(g.queue_max)
        self.pending: tuple[int, tuple] | None = None  # (trip, batch) until acknowledged
        self.log_ticks = max(1, round(g.log_interval_s / self.p.world.tick_s))
        self.searched_ticks = 0
        self.last_search_tick = 0
        self.grid_n = scenario.grid_n
        self.cells: list[tuple[int, int]] = []  # the block's cells still to visit (<= 9)
        self.search = Lanes(self) if self.m.sweep else Spiral(self)  # how it searches a cell
        self.to_block = False
        self.searching_block = False
        self.pos = (0.0, 0.0)
        self.resume_at: tuple[float, float] | None = None  # where a find cut the block's search
        self.aimed: tuple[float, float] | None = None  # a leg with a deadline: its target
        self.deadline = NEVER

    @property
    def queue_fill(self) -> int:
        return len(self.queue)

    def step(self, obs: Observation) -> Command:
        self.pos = (obs.x, obs.y)
        if obs.picked_up and (self.searching_block or self.to_block):
            self.resume_at = self.pos  # a resumed block goes on from the find
        return super().step(obs)

    def in_block(self) -> bool:
        return self.search.busy() or bool(self.cells)

    def _drop_block(self) -> None:
        self.search.clear()
        self.cells, self.resume_at = [], None

    # -- the visit queue ---------------------------------------------------------
    def _start_search(self, obs: Observation, informed: bool) -> Command:
        self.last_search_tick = obs.tick
        self.searching_block = False
        return super()._start_search(obs, informed)

    def on_search_gate(self, obs: Observation) -> None:
        self.searched_ticks += obs.tick - self.last_search_tick
        self.last_search_tick = obs.tick
        while self.searched_ticks >= self.log_ticks:
            self.queue.append(obs.x, obs.y)
            self.searched_ticks -= self.log_ticks

    # -- the nest ------------------------------------------------------------------
    def keeps_site(self, drawn: bool) -> bool:
        # sweep_over_fidelity: a find in the block is followed up by the block's search,
        # resumed from the find
        return drawn and not (self.m.resume and self.m.sweep_over_fidelity and self.resume_at is not None)

    def make_request(self, lay_at, want_waypoint: bool) -> ServerRequest:
        if self.pending is None and len(self.queue):
            self.pending = (self.trip, self.queue.freeze())
        trip, batch = self.pending if self.pending else (self.trip, ())
        keeps_block = self.m.resume and self.in_block()  # resume: it still has its block
        return ServerRequest(
            robot_id=self.robot_id,
            boot_id=self.boot_id,
            trip=trip,
            batch=batch,
            lay_at=lay_at,
            want_waypoint=want_waypoint,
            want_block=not self.follow_site and not keeps_block,
        )

    def on_reply(self, reply: ServerReply | None) -> None:
        if reply is not None and reply.acked and self.pending and reply.trip == self.pending[0]:
            self.pending = None
        self.to_block = False
        self.searching_block = False

    def _leave_nest(self, obs: Observation, reply: ServerReply | None) -> Command:
        if self.m.resume and self.in_block() and not self.follow_site and (reply is None or reply.waypoint is None):
            self.on_reply(reply)
            self.found = self.gave_up = False
            return self._resume(obs)
        if not self.m.resume:
            self._drop_block()
        return super()._leave_nest(obs, reply)  # site, pheromone or a new block first

    def _resume(self, obs: Observation) -> Command:
        self.state = DEPARTING
        self.informed = False
        self.to_block = True
        if self.resume_at is not None:
            self.target = self.resume_at
        elif self.search.busy():
            self.target = self.search.resume()
        elif not self._next_cell():
            return self._block_done(obs)
        self.resume_at = None
        return self._block_travel(obs)

    # -- the grid-guided search -------------------------------------------------
    def depart_to_block(self, obs: Observation, block) -> Command:
        self._drop_block()
        self.cells = motion.block_order(tuple(block), self.p.gcfa.block_cells, self.grid_n)
        self._next_cell()
        self.state = DEPARTING
        self.informed = False
        self.to_block = True
        return self._block_travel(obs)

    def _next_cell(self) -> bool:
        while self.cells:
            ix, iy = self.cells.pop(0)
            bounds = motion.cell_bounds(ix, iy, self.scenario.arena_m, self.scenario.cell_m, self.half)
            if bounds[2] <= bounds[0] or bounds[3] <= bounds[1]:
                continue
            self.target = self.search.start(bounds, self.pos)
            return True
        if self.m.sweep:
            self.search.clear()
        return False

    def _block_travel(self, obs: Observation) -> Command:
        if not (self.m.sense_travel or self.m.sweep):
            sense = self.p.sensing.detect_while_travelling
            wake = self.next_gate(obs.tick, self.search_gate) if sense else NEVER
            return self._command(obs, DEPARTING, self.target, wake, self.p.search.arrival_m, sense)
        sense = self.m.sense_travel or self.p.sensing.detect_while_travelling
        tol = ARRIVAL_M if self.m.sweep else self.p.search.arrival_m
        return self._aim(obs, DEPARTING, tol, sense)

    def _departing(self, obs: Observation) -> Command:
        if not self.to_block:
            return super()._departing(obs)
        if not (obs.arrived or self._blocked(obs)):
            return self._block_travel(obs)
        self.to_block = False
        self.state = SEARCHING
        self.searching_block = True
        self.last_search_tick = obs.tick
        if not self.m.sweep:  # at the first spiral point: the spiral is searching
            self.walk_heading = obs.heading
            return self._next_in_block(obs)
        waypoint = self.search.resume()
        if self.target != waypoint:  # at the point of the last find: go on from there
            self.target = waypoint
            return self._search_command(obs)
        return self._next_in_block(obs)

    def _searching(self, obs: Observation) -> Command:
        if not self.searching_block:
            return super()._searching(obs)
        gate = self.at_gate(obs.tick, self.search_gate)
        if not self.m.sweep:
            if gate:
                self.on_search_gate(obs)
                if not self.m.no_give_up and self.p.gcfa.spiral_give_up and self._gives_up(obs):
                    self.gave_up = True
                    self.searching_block = False
                    return self._return(obs)
            return self._next_in_block(obs) if obs.arrived else self._search_command(obs)
        if gate:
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
            if self.m.return_when_done and not (self.search.busy() or self.cells):
                return self._block_done(obs)
            if self.search.busy():
                self.target = self.search.next()
            elif not self._next_cell():  # after the 81st point: the uninformed walk
                self.searching_block = False
                self.informed = False
                self.walk_heading = obs.heading
                return self._walk(obs)
            return self._search_command(obs)
        waypoint = self.search.next()
        if waypoint is not None:
            self.target = waypoint
            return self._search_command(obs)
        if self.m.log_cells:  # the cell is swept: its centre tells the server so
            self.queue.append(*self.search.sweep.centre())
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
        return self.search.state if self.searching_block else SEARCHING
