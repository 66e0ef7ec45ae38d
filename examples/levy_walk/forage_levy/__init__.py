"""A Lévy-walk forager: a swarm-forage controller plugin written against forage_api alone.

Each robot searches by a Lévy walk: straight legs in uniformly random directions, their
lengths drawn from a power law p(l) ~ l^-mu (l >= min_leg_m, cut at max_leg_m), sensing
at every search gate. A find is carried home; in the nest the robot asks the server for
a pheromone waypoint (and lays one where it found a resource among others), then departs
to the waypoint, back to its own last find (site fidelity) or from the nest, and walks
again. A walk that finds nothing for give_up_s goes home for news.
"""

from __future__ import annotations

import math

import forage_api as api

__version__ = "0.1.0"

WALKING, RETURNING, NEST, TRAVELLING = "walking", "returning", "nest", "travelling"


class LevyWalk:
    """Lévy-walk search with optional pheromone recruitment and site fidelity."""

    PARAMS = (
        api.Param("mu", 2.0, "the leg lengths' power-law exponent (2: the optimal Lévy forager)", 1.1, 3.0),
        api.Param("min_leg_m", 0.2, "the shortest leg", 0.01, 5.0),
        api.Param("max_leg_m", 8.0, "legs are cut at this length", 0.1, 100.0),
        api.Param("give_up_s", 600.0, "go home after this long without a find (0: never)", 0.0, 1e6),
        api.Param("recruit", True, "ask for pheromone waypoints and lay one at a rich find"),
        api.Param("fidelity", 0.5, "probability of returning to the last find when no waypoint is given", 0.0, 1.0),
    )

    def __init__(self, setup: api.Setup):
        sc, p = setup.scenario, setup.scenario.params
        self.robot_id, self.boot_id, self.rng, self.k = setup.robot_id, setup.boot_id, setup.rng, setup.params
        self.tick_s = p.world.tick_s
        self.half = sc.arena_m / 2 - p.world.forage_margin_m  # targets stay in the forage range
        self.gate = max(1, round(p.search.gate_s / self.tick_s))
        self.arrival_m = p.robot.arrival_m
        # the bounded state: a handful of scalars and two points
        self.trip = 0
        self.state = NEST
        self.target: api.Point | None = None
        self.site: api.Point | None = None  # the last find
        self.rich = False  # the last find had others near it
        self.search_since = 0

    @property
    def queue_fill(self) -> int:
        return 0  # it keeps no positions for upload

    def step(self, obs: api.Observation) -> api.Command:
        if self.state == NEST:
            return self._in_nest(obs)
        if obs.picked_up:
            self.site, self.rich = (obs.x, obs.y), obs.density > 1
            return self._go_home(obs)
        if self.state == RETURNING:
            return self._nest_visit(obs) if obs.in_nest else self._go_home(obs)
        if self.state == TRAVELLING:
            return self._walk(obs, new_leg=True) if obs.arrived else self._move(obs, api.NEVER, sense=False)
        return self._walking(obs)

    def _walking(self, obs: api.Observation) -> api.Command:
        give_up = self.k.give_up_s > 0 and (obs.tick - self.search_since) * self.tick_s >= self.k.give_up_s
        if give_up:
            return self._go_home(obs)
        return self._walk(obs, new_leg=obs.arrived)

    def _walk(self, obs: api.Observation, new_leg: bool) -> api.Command:
        if self.state != WALKING:
            self.state, self.search_since = WALKING, obs.tick
        if new_leg or self.target is None:
            self.target = self._leg(obs.x, obs.y)
        return self._move(obs, (obs.tick // self.gate + 1) * self.gate, sense=True)

    def _leg(self, x: float, y: float) -> api.Point:
        """One Lévy leg from (x, y): inverse-transform sampling of the truncated power law."""
        u = self.rng.random()
        length = min(self.k.min_leg_m * (1 - u) ** (-1 / (self.k.mu - 1)), self.k.max_leg_m)
        theta = self.rng.uniform(-math.pi, math.pi)
        return (self._clip(x + length * math.cos(theta)), self._clip(y + length * math.sin(theta)))

    def _clip(self, v: float) -> float:
        return max(-self.half, min(self.half, v))

    def _go_home(self, obs: api.Observation) -> api.Command:
        self.state, self.target = RETURNING, (0.0, 0.0)
        if obs.in_nest:
            return self._nest_visit(obs)
        return self._move(obs, api.NEVER, sense=False)

    def _nest_visit(self, obs: api.Observation) -> api.Command:
        """Delivered (the world did): one request to the server, then wait for its reply."""
        self.state, self.trip = NEST, self.trip + 1
        lay = self.site if self.k.recruit and self.rich else None
        request = api.ServerRequest(
            self.robot_id, self.boot_id, self.trip, lay_at=lay, want_waypoint=bool(self.k.recruit)
        )
        self.rich = False
        return api.Command(target=None, wake_tick=obs.tick + 1, state=NEST, request=request)

    def _in_nest(self, obs: api.Observation) -> api.Command:
        if self.trip == 0:  # time 0, or a restart: walk out from here
            self.search_since = obs.tick
            return self._walk(obs, new_leg=True)
        if obs.reply is None and not obs.server_lost:
            return api.Command(target=None, wake_tick=obs.tick + 1, state=NEST)
        waypoint = obs.reply.waypoint if obs.reply is not None else None
        if waypoint is None and self.site is not None and self.rng.random() < self.k.fidelity:
            waypoint = self.site
        if waypoint is None:
            return self._walk(obs, new_leg=True)
        self.state, self.target = TRAVELLING, (float(waypoint[0]), float(waypoint[1]))
        return self._move(obs, api.NEVER, sense=False)

    def _move(self, obs: api.Observation, wake: int, sense: bool) -> api.Command:
        return api.Command(
            target=self.target, wake_tick=wake, tolerance_m=self.arrival_m, sense=sense, state=self.state
        )
