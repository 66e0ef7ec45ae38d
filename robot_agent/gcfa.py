"""The Grid-based Complete Foraging Algorithm brain: CPFA plus the visitation grid.

Adds the bounded visit queue (one position every 25 s of searching, at most
Q_max), the frozen upload batch (resent unchanged until acknowledged), and
the grid-guided search: the server's least-visited block, its cells in the
fixed counter-clockwise order with a spiral in each, then the random walk.
"""

from __future__ import annotations

from forage_api import NEVER, Command, Observation, ServerReply, ServerRequest, Setup
from robot_agent import motion
from robot_agent.cpfa import DEPARTING, SEARCHING, CpfaBrain
from robot_agent.visit_queue import VisitQueue

SPIRAL = "spiral"


class GcfaBrain(CpfaBrain):
    uses_grid = True

    def __init__(self, setup: Setup):
        super().__init__(setup)
        scenario = setup.scenario
        g = self.p.gcfa
        self.queue = VisitQueue(g.queue_max)
        self.pending: tuple[int, tuple] | None = None  # (trip, batch) until acknowledged
        self.log_ticks = max(1, round(g.log_interval_s / self.p.world.tick_s))
        self.searched_ticks = 0
        self.last_search_tick = 0
        self.grid_n = scenario.grid_n
        self.cells: list[tuple[int, int]] = []  # the block's cells still to visit (<= 9)
        self.points: list[tuple[float, float]] = []  # this cell's spiral points still to visit
        self.to_block = False
        self.searching_block = False

    @property
    def queue_fill(self) -> int:
        return len(self.queue)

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

    def make_request(self, lay_at, want_waypoint: bool) -> ServerRequest:
        if self.pending is None and len(self.queue):
            self.pending = (self.trip, self.queue.freeze())
        trip, batch = self.pending if self.pending else (self.trip, ())
        return ServerRequest(
            robot_id=self.robot_id,
            boot_id=self.boot_id,
            trip=trip,
            batch=batch,
            lay_at=lay_at,
            want_waypoint=want_waypoint,
            want_block=not self.follow_site,
        )

    def on_reply(self, reply: ServerReply | None) -> None:
        if reply is not None and reply.acked and self.pending and reply.trip == self.pending[0]:
            self.pending = None
        self.to_block = False
        self.searching_block = False

    # -- the grid-guided search -------------------------------------------------
    def depart_to_block(self, obs: Observation, block) -> Command:
        self.cells = motion.block_order(tuple(block), self.p.gcfa.block_cells, self.grid_n)
        self._next_cell()
        self.state = DEPARTING
        self.informed = False
        self.to_block = True
        return self._block_travel(obs)

    def _next_cell(self) -> bool:
        while self.cells:
            ix, iy = self.cells.pop(0)
            x0, y0, x1, y1 = motion.cell_bounds(ix, iy, self.scenario.arena_m, self.scenario.cell_m, self.half)
            if x1 <= x0 or y1 <= y0:
                continue
            cx, cy = float(self.rng.uniform(x0, x1)), float(self.rng.uniform(y0, y1))
            self.points = motion.spiral_points(cx, cy, self.p.gcfa.spiral_radius_m, self.half)
            self.target = self.points.pop(0)
            return True
        return False

    def _block_travel(self, obs: Observation) -> Command:
        sense = self.p.sensing.detect_while_travelling
        wake = self.next_gate(obs.tick, self.search_gate) if sense else NEVER
        return self._command(obs, DEPARTING, self.target, wake, self.p.search.arrival_m, sense)

    def _departing(self, obs: Observation) -> Command:
        if not self.to_block:
            return super()._departing(obs)
        if obs.arrived:  # at the first spiral point: the spiral is searching
            self.to_block = False
            self.state = SEARCHING
            self.searching_block = True
            self.last_search_tick = obs.tick
            self.walk_heading = obs.heading
            return self._next_in_block(obs)
        return self._block_travel(obs)

    def _searching(self, obs: Observation) -> Command:
        if not self.searching_block:
            return super()._searching(obs)
        if self.at_gate(obs.tick, self.search_gate):
            self.on_search_gate(obs)
            if self.p.gcfa.spiral_give_up and self._gives_up(obs):
                self.gave_up = True
                self.searching_block = False
                return self._return(obs)
        if obs.arrived:
            return self._next_in_block(obs)
        return self._search_command(obs)

    def _next_in_block(self, obs: Observation) -> Command:
        if self.points:
            self.target = self.points.pop(0)
        elif not self._next_cell():  # after the 81st point: the uninformed walk
            self.searching_block = False
            self.informed = False
            self.walk_heading = obs.heading
            return self._walk(obs)
        return self._search_command(obs)

    def state_name(self) -> str:
        return SPIRAL if self.searching_block else SEARCHING
