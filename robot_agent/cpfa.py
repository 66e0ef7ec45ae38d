"""The Central Place Foraging Algorithm brain (docs/model.md), and the core GCFA's brain
is built on (robot_agent/gcfa.py).

A small state machine: ``step(observation) -> command``. It is woken only at
the gates it asks for (global multiples of the 0.5 s and 5 s periods, as in
the reference code) or on an event (arrived, picked up, entered the nest,
server reply), and answers with a set-point and its next wake-up.

Built with the grid (``grid = True``), it holds GCFA's two parts: the visit log
(robot_agent/visit_queue.py), which its searching fills and its requests upload, and
the block search (robot_agent/block_search.py), which its wakes in and on the way to a
server's block are handed to. Without them it is CPFA.
"""

from __future__ import annotations

import dataclasses
import math

from forage_api import NEVER, Command, Observation, ServerReply, ServerRequest, Setup
from protocol.scenario import PlusParams
from robot_agent import motion
from robot_agent.block_search import BlockSearch
from robot_agent.cell_search import ARRIVAL_M
from robot_agent.visit_queue import VisitLog

DEPARTING, SEARCHING, SURVEYING, RETURNING, NEST = ("departing", "searching", "surveying", "returning", "nest")
# GCFA: every switch of GCFA+ off
FAITHFUL = dataclasses.replace(
    PlusParams(), **{f.name: False for f in dataclasses.fields(PlusParams) if isinstance(f.default, bool)}
)


class CpfaBrain:
    """CPFA: uninformed departure, random walk, site fidelity and pheromone recruitment."""

    grid = False  # built with GCFA's visit log and block search

    def __init__(self, setup: Setup):
        robot_id, scenario = setup.robot_id, setup.scenario
        self.robot_id = robot_id
        self.boot_id = setup.boot_id
        self.rng = setup.rng
        p = self.p = scenario.params
        self.scenario = scenario
        self.half = scenario.arena_m / 2 - p.world.forage_margin_m
        tick = p.world.tick_s
        self.search_gate = max(1, round(p.search.gate_s / tick))
        self.give_up_gate = max(1, round(p.cpfa.give_up_gate_s / tick))
        self.switch_gate = max(1, round(p.cpfa.switch_gate_s / tick))
        self.survey_ticks = round(2 * math.pi / p.robot.turn_rate_rps / tick)
        self.survey_turns = p.cpfa.survey == "turns"
        self.body_walk = p.search.walk == "argos"
        self.edge_held = self.body_walk and p.search.edge_target == "held"
        self.sigma = math.radians(p.cpfa.uninformed_sigma_deg)
        # global gates (the reference: SimulationTick() % period == 0) or, spread, robot i's
        # gates i ticks later, so that a large swarm is not woken in one burst
        self.phase = robot_id if p.search.gate_phase == "spread" else 0
        self.start_tick = robot_id % scenario.start_ticks  # its time-0 decision
        # the bounded state: O(1) fields
        self.state = NEST
        self.trip = 0
        self.target: tuple[float, float] | None = None
        self.informed = False  # departing to / searching around a known site
        self.informed_steps = 0
        self.walk_heading = 0.0
        self.site: tuple[float, float] | None = None  # site fidelity location
        self.site_density = 0
        self.gave_up = False
        self.found = False
        self.follow_site = False
        self.survey_end = 0
        self.survey_count = 0  # survey = "turns": how many of its headings the body has faced
        self.to_centre = False  # start = "centre": on its way to the nest centre at time 0
        self.m = (scenario.plus or FAITHFUL) if self.grid else None  # GCFA+'s switches
        self.log = VisitLog(p.gcfa.queue_max, max(1, round(p.gcfa.log_interval_s / tick))) if self.grid else None
        self.blocks = BlockSearch(self) if self.grid else None

    @property
    def queue_fill(self) -> int:
        return len(self.log) if self.log is not None else 0

    # -- the decision loop ---------------------------------------------------
    def step(self, obs: Observation) -> Command:
        if self.blocks is not None:
            self.blocks.see(obs)
        if self.state == NEST:
            return self._waiting_in_nest(obs)
        if obs.picked_up:
            return self._survey(obs)
        if self.state == DEPARTING:
            return self._departing(obs)
        if self.state == SEARCHING:
            return self._searching(obs)
        if self.state == SURVEYING:
            return self._surveying(obs)
        if obs.in_nest:  # RETURNING
            return self._nest_decision(obs)
        return self.command(obs, RETURNING, (0.0, 0.0), NEVER, self.p.robot.arrival_m)

    # -- states ------------------------------------------------------------
    def _waiting_in_nest(self, obs: Observation) -> Command:
        if obs.reply is not None or obs.server_lost:
            return self._leave_nest(obs, obs.reply)
        if self.trip == 0:  # a fresh brain: at time 0, or rebooted in place
            if obs.tick < self.start_tick:
                return self._hold(obs, NEST, self.start_tick)
            if self.p.cpfa.start == "centre" and (obs.tick == self.start_tick or self.to_centre):
                return self._to_centre(obs)
            if obs.tick == self.start_tick or obs.in_nest:
                return self._nest_decision(obs)
            return self._start_search(obs, informed=False)
        return self._hold(obs, NEST)

    def _to_centre(self, obs: Observation) -> Command:
        """CPFA-ARGoS's start: its first target is the nest centre, and it departs once within
        the arrival tolerance of it, at a departing gate."""
        self.to_centre = True
        if obs.arrived or (self.target == (0.0, 0.0) and not self._off_target(obs)):
            if self.at_gate(obs.tick, self.switch_gate):
                self.to_centre = False
                return self._nest_decision(obs)
            return self._hold(obs, NEST, self.next_gate(obs.tick, self.switch_gate))
        self.target = (0.0, 0.0)
        return self.command(obs, NEST, self.target, NEVER, self.p.robot.arrival_m)

    def _surveying(self, obs: Observation) -> Command:
        if self.survey_turns:
            return self._survey_turn(obs)
        if obs.tick >= self.survey_end:
            return self.go_home(obs)
        return self._hold(obs, SURVEYING, self.survey_end)

    def _survey_turn(self, obs: Observation) -> Command:
        """CPFA-ARGoS's survey: face headings k x 3.14 / 2 (its constant), k = 0..4, in
        turn, a step's length ahead as the target; counted once the body faces each."""
        if self.survey_count > 4:
            self.survey_count = 0
            return self.go_home(obs)
        facing = self.survey_count * 3.14 / 2
        self.target = (obs.x + self.p.search.step_m * math.cos(facing), obs.y + self.p.search.step_m * math.sin(facing))
        if abs(math.remainder(obs.heading - facing, 2 * math.pi)) < self.p.robot.turn_tolerance_rad:
            self.survey_count += 1
        return self.command(obs, SURVEYING, self.target, obs.tick + 1, self.p.robot.arrival_m)

    def _departing(self, obs: Observation) -> Command:
        if self.blocks is not None and self.blocks.to_block:
            return self.blocks.departing(obs)
        if self.informed:
            if obs.arrived:
                return self._start_search(obs, informed=True)
            return self._travel(obs)
        if self.at_gate(obs.tick, self.switch_gate) and self.rng.random() < self.p.cpfa.p_switch_search:
            return self._start_search(obs, informed=False)._replace(stop=True)
        if obs.arrived:
            self.target = motion.wall_point(self.half, self.rng)
        return self._travel(obs)

    def _travel(self, obs: Observation) -> Command:
        wake = self.next_gate(obs.tick, self.switch_gate) if not self.informed else NEVER
        sense = self.p.sensing.detect_while_travelling
        if sense:
            wake = min(wake, self.next_gate(obs.tick, self.search_gate))
        return self.command(obs, DEPARTING, self.target, wake, self.p.robot.arrival_m, sense)

    def _start_search(self, obs: Observation, informed: bool) -> Command:
        self.state = SEARCHING
        if self.log is not None:
            self.log.count_from(obs.tick)
            self.blocks.searching = False
        self.informed = informed
        self.informed_steps = 0
        self.walk_heading = obs.heading
        return self.walk(obs)

    def _searching(self, obs: Observation) -> Command:
        if self.blocks is not None and self.blocks.searching:
            return self.blocks.searching_wake(obs)
        if not self.at_gate(obs.tick, self.search_gate):  # reached the step early: wait for the gate
            return self.command(obs, self.state_name(), None, self.next_gate(obs.tick, self.search_gate), 0.0, True)
        if self.log is not None:
            self.log.searched(obs.tick, obs.x, obs.y)
        if self.gives_up(obs):
            self.gave_up = True
            return self.go_home(obs)
        return self.walk(obs)

    def gives_up(self, obs: Observation) -> bool:
        return self.at_gate(obs.tick, self.give_up_gate) and self.rng.random() < self.p.cpfa.p_give_up

    def walk(self, obs: Observation) -> Command:
        """One step of the correlated random walk: from the walk's own heading, reflected at
        the forage range's edge; or (search.walk = "argos") from the body's heading, an
        informed step only once the last is reached, and the edge left to the body."""
        c = self.p.cpfa
        if self.informed:
            if self.body_walk and self.target is not None and self._off_target(obs):
                return self.search_command(obs, tolerance=0.0)
            turn = motion.informed_turn(c.informed_turn, self.sigma, c.informed_decay, self.informed_steps, self.rng)
            self.informed_steps += 1
        else:
            turn = motion.uninformed_turn(self.sigma, self.rng)
        step = self.p.search.step_m
        if self.body_walk:
            heading = obs.heading + turn
            self.target = (obs.x + step * math.cos(heading), obs.y + step * math.sin(heading))
            if self.edge_held and (abs(self.target[0]) > self.half or abs(self.target[1]) > self.half):
                # the body turns and stays (world/argos_body.py); the brain's target is where it
                # stands, so that it is at its target and takes its next step at the next gate
                step_target, self.target = self.target, (obs.x, obs.y)
                wake = self.next_gate(obs.tick, self.search_gate)
                return self.command(obs, self.state_name(), step_target, wake, 0.0, True)
        else:
            self.target, self.walk_heading = motion.step_target(obs.x, obs.y, self.walk_heading + turn, step, self.half)
        return self.search_command(obs, tolerance=0.0)

    def _off_target(self, obs: Observation) -> bool:
        return math.hypot(obs.x - self.target[0], obs.y - self.target[1]) >= self.p.robot.arrival_m

    def search_command(self, obs: Observation, tolerance: float | None = None) -> Command:
        if self.blocks is not None and self.blocks.sweeping():
            return self.blocks.aim(obs, self.state_name(), ARRIVAL_M, True)
        tol = self.p.search.arrival_m if tolerance is None else tolerance
        return self.command(obs, self.state_name(), self.target, self.next_gate(obs.tick, self.search_gate), tol, True)

    def state_name(self) -> str:
        return self.blocks.state() if self.blocks is not None else SEARCHING

    def _survey(self, obs: Observation) -> Command:
        self.state = SURVEYING
        self.found = True
        self.gave_up = False
        self.site = (obs.x, obs.y)
        self.site_density = obs.density
        if self.survey_turns:
            self.survey_count = 0
            return self._survey_turn(obs)
        self.survey_end = obs.tick + self.survey_ticks
        return self._hold(obs, SURVEYING, self.survey_end)

    def go_home(self, obs: Observation) -> Command:
        self.state = RETURNING
        self.target = (0.0, 0.0)
        if obs.in_nest:
            return self._nest_decision(obs)
        return self.command(obs, RETURNING, self.target, NEVER, self.p.robot.arrival_m)

    # -- in the nest -----------------------------------------------------------
    def _nest_decision(self, obs: Observation) -> Command:
        """Deliver (the world did), then choose how to leave; ask the server."""
        self.state = NEST
        self.trip += 1
        c = self.p.cpfa
        lay_at = None
        self.follow_site = False
        if self.found and not self.gave_up:
            if self.rng.random() < motion.poisson_cdf(self.site_density, c.lay_pheromone_rate):
                lay_at = self.site
            drawn = self.rng.random() < motion.poisson_cdf(self.site_density, c.site_fidelity_rate)
            self.follow_site = drawn and not (self.blocks is not None and self.blocks.overrides_site())
        want_waypoint = not self.follow_site and (not self.gave_up or c.waypoint_after_give_up)
        trip, batch = self.log.upload(self.trip) if self.log is not None else (self.trip, ())
        request = ServerRequest(
            robot_id=self.robot_id,
            boot_id=self.boot_id,
            trip=trip,
            batch=batch,
            lay_at=lay_at,
            want_waypoint=want_waypoint,
            want_block=self.blocks is not None and not self.follow_site and not self.blocks.keeps_block(),
        )
        return Command(
            target=None, wake_tick=obs.tick + 1, tolerance_m=self.p.robot.arrival_m, state=NEST, request=request
        )

    def _leave_nest(self, obs: Observation, reply: ServerReply | None) -> Command:
        self.found = False
        self.gave_up = False
        if self.blocks is not None:
            self.log.ack(reply)
            resumed = self.blocks.leave(obs, reply, self.follow_site)
            if resumed is not None:
                return resumed
        if self.follow_site and self.site is not None:
            return self._depart_informed(obs, self.site)
        if reply is not None and reply.waypoint is not None:
            return self._depart_informed(obs, reply.waypoint)
        if reply is not None and reply.block is not None and self.blocks is not None:
            return self.blocks.depart(obs, reply.block)
        self.state = DEPARTING
        self.informed = False
        self.target = motion.wall_point(self.half, self.rng)
        return self._travel(obs)

    def _depart_informed(self, obs: Observation, point) -> Command:
        self.state = DEPARTING
        self.informed = True
        self.target = (float(point[0]), float(point[1]))
        return self._travel(obs)

    # -- helpers -------------------------------------------------------------
    def at_gate(self, tick: int, period: int) -> bool:
        return (tick - self.phase) % period == 0

    def next_gate(self, tick: int, period: int) -> int:
        return motion.next_multiple(tick - self.phase, period) + self.phase

    def _hold(self, obs: Observation, state: str, wake: int | None = None) -> Command:
        return Command(target=None, wake_tick=obs.tick + 1 if wake is None else wake, state=state)

    def command(self, obs, state, target, wake, tolerance, sense=False) -> Command:
        return Command(target=target, wake_tick=wake, tolerance_m=tolerance, sense=sense, state=state)
