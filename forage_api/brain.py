"""What a controller is: built from a ``Setup``, it meets ``Brain``; ``Controller`` is a
base that carries what every controller holds."""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from protocol.messages import Command, Observation, Point, ServerRequest
from protocol.scenario import Scenario

NEVER = 2**62  # a wake tick that never comes: wake me only on an event
WORLD_VERSION = "1.1"  # of World: a field is only ever added


class World(NamedTuple):
    """What a brain of this field may know of its world and its body (API 1.1): the
    arena, the nest, the clock, the gates and what the body can do. Positions are metres
    from the nest's centre, which is the arena's centre."""

    arena_m: float  # the arena's side; it spans -arena_m/2 .. arena_m/2 on each axis
    nest_radius_m: float  # the nest is the disc of this radius around (0, 0)
    robots: int  # robots in the swarm, ids 0 .. robots - 1
    tick_s: float  # simulated seconds a tick
    forage_m: float  # targets within -forage_m .. forage_m on each axis are reachable
    gate_ticks: int  # the search's decision gate, in ticks (sense and decide on its multiples)
    arrival_m: float  # a set-point counts as reached within this (Command.tolerance_m's usual value)
    reach_m: float  # a resource within this of the body is picked up when sensing
    speed_mps: float  # the body's top speed
    cell_m: float  # the side of the server's grid cells
    grid_n: int  # the server's grid is grid_n x grid_n cells; cell (0, 0) at (-arena_m/2, -arena_m/2)
    version: str = WORLD_VERSION  # of this view


def world_of(scenario: Scenario) -> World:
    p = scenario.params
    return World(
        arena_m=scenario.arena_m,
        nest_radius_m=p.world.nest_radius_m,
        robots=scenario.robots,
        tick_s=p.world.tick_s,
        forage_m=scenario.arena_m / 2 - p.world.forage_margin_m,
        gate_ticks=max(1, round(p.search.gate_s / p.world.tick_s)),
        arrival_m=p.robot.arrival_m,
        reach_m=p.sensing.reach_m,
        speed_mps=p.robot.speed_mps,
        cell_m=scenario.cell_m,
        grid_n=scenario.grid_n,
    )


class Setup(NamedTuple):
    """What a controller is built from (its one constructor argument)."""

    robot_id: int  # 0 .. scenario.robots - 1
    boot_id: int  # 0 at the start, one more at each restart: the same in every harness
    scenario: Scenario  # every parameter of the run (read-only); a brain needs only ``world``
    rng: np.random.Generator  # the brain's own seeded stream: every random choice draws from it
    params: Any  # the plugin's PARAMS as a named tuple of their values (empty for the built-ins)
    world: World | None = None  # API 1.1: what a brain may know of its world (the harness fills it)


@runtime_checkable
class Brain(Protocol):
    """A controller: the robot process holds one, and so does the in-process engine.

    ``trip`` and ``queue_fill`` are read after every step for telemetry (the dashboard's
    trips and queue columns) when a brain has them; ``step`` is all the decision there is.
    """

    def step(self, obs: Observation) -> Command:
        """The answer to one wake: a set-point, the next wake tick and maybe a request."""
        ...


class Controller:
    """A base a controller may build on (API 1.1): it keeps the setup's identity, stream,
    parameters and world view, numbers its requests' trips and fills in their identity,
    so that a subclass writes ``step`` and its own state only."""

    PARAMS: tuple = ()
    queue_fill = 0  # positions held for upload: a brain that keeps some says how many

    def __init__(self, setup: Setup):
        self.robot_id, self.boot_id, self.rng, self.params = setup.robot_id, setup.boot_id, setup.rng, setup.params
        self.world = setup.world if setup.world is not None else world_of(setup.scenario)
        self.trip = 0  # nest visits with a request so far: the trip of the newest request

    def request(self, *, new_trip: bool = True, **fields: Any) -> ServerRequest:
        """A server request with this robot's identity and trip (one more with a
        ``new_trip``; the same one to send a batch again): ``batch``, ``lay_at``,
        ``want_waypoint``, ``want_block`` as ServerRequest has them."""
        if new_trip:
            self.trip += 1
        return ServerRequest(self.robot_id, self.boot_id, self.trip, **fields)

    def step(self, obs: Observation) -> Command:
        raise NotImplementedError(f"{type(self).__name__} must define step(obs)")

    def clamp(self, x: float, y: float) -> Point:
        """(x, y) moved into the forage range, where a target is reachable."""
        h = self.world.forage_m
        return min(max(x, -h), h), min(max(y, -h), h)
