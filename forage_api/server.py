"""What a server strategy is: what the central server decides, as a plugin.

The server process keeps what it *enforces*: who may ask (identities, boots), one
request a nest visit, that an upload holds only places the body passed, the store's
durability and the audit. A strategy sees only what passed those checks and decides
the rest: what an accepted request does to the server's board (a pheromone laid,
cells reserved) and what its reply carries (a waypoint, a block). So no strategy
can weaken a security rule, and every strategy's decisions are stored and audited
alike.

A strategy is a class built from one ``ServerSetup`` with ``decide(visit, board) ->
Decision``. It draws every random choice from ``setup.rng`` (the server's stream,
stored with each commit, so that a restarted server draws on from where it was). If
it keeps state of its own beyond the board, it says so with ``save() -> value`` (made
of dicts, lists, text, numbers, true/false and null) and ``load(value)``: the server
stores what ``save`` gives with each commit, and a restarted server ``load``s it.
docs/controllers.md is the tutorial and the reference.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from protocol.messages import Point
from protocol.scenario import Scenario

Cell = tuple[int, int]  # (ix, iy): ix from the arena's west edge, iy from its south edge


class ServerSetup(NamedTuple):
    """What a strategy is built from (its one constructor argument)."""

    scenario: Scenario  # the arena, the swarm and every parameter (read-only)
    rng: np.random.Generator  # the server's seeded stream: every random choice draws from it
    params: Any  # the strategy's PARAMS as a named tuple of their values (``strategy.<name>``)


class Visit(NamedTuple):
    """A request the server accepted, as the strategy sees it."""

    robot_id: int  # the robot that asked (the server checked it is who it says)
    boot_id: int  # 0, then one more at each restart of the robot's brain
    trip: int  # the robot's trip number (0: nothing uploaded)
    now_s: float  # simulated time of the request's handling
    cells: tuple[Cell, ...]  # the grid cells its upload added to the board's visits, just now
    lay_at: Point | None  # the robot asks for a pheromone here (where it found resources)
    want_waypoint: bool  # the robot asks for a pheromone waypoint
    want_block: bool  # the robot asks for a block to search


class Decision(NamedTuple):
    """What the reply to a visit carries."""

    waypoint: Point | None = None  # a place to go and search (Observation.reply.waypoint)
    block: Cell | None = None  # a cell to search around (Observation.reply.block)
    fields: Mapping[str, bool | int | float | str] = {}  # its own, to the brain: at most 8, keys and text <= 32 chars


class Board(Protocol):
    """The server's board, kept by the server (stored, audited, shown on the dashboard):
    the visits robots uploaded to each cell, the cells reserved, the pheromone waypoints."""

    n: int  # the grid is n x n cells
    cell_m: float  # a cell's side
    visits: np.ndarray  # [ix, iy] -> uploaded visits (read-only)
    reservations: np.ndarray  # [ix, iy] -> reservations (read-only)
    covered: np.ndarray  # [ix, iy] -> whether an obstacle covers the cell's centre (read-only)

    def cell_of(self, x: float, y: float) -> Cell:
        """The cell holding (x, y), in metres from the nest."""
        ...

    def centre_of(self, cell: Cell) -> Point:
        """The middle of a cell, in metres from the nest."""
        ...

    def reserve(self, cells: tuple[Cell, ...]) -> None:
        """Each cell's reservations one more (they count as visits when blocks are chosen)."""
        ...

    def least_visited_block(self, side: int, rng: np.random.Generator, near_first: bool = False) -> Cell:
        """The centre cell of a side x side block with the fewest visits and reservations,
        uniformly among ties (``near_first``: among the ties nearest the nest); never a
        block centred on a covered cell."""
        ...

    def lay(self, x: float, y: float, now_s: float) -> None:
        """A pheromone waypoint laid at (x, y) now (it decays at ``cpfa.pheromone_decay``)."""
        ...

    def choose_waypoint(self, now_s: float, rng: np.random.Generator) -> Point | None:
        """A pheromone waypoint drawn in proportion to its weight now, or None if none is left."""
        ...


@runtime_checkable
class ServerStrategy(Protocol):
    """A strategy: the server holds one and asks it once for every accepted request, in
    the order of the requests (robot-id order within a tick)."""

    def decide(self, visit: Visit, board: Board) -> Decision:
        """The reply's content; what it lays and reserves on ``board`` is stored with it."""
        ...
