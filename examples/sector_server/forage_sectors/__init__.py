"""Sector assignment: each robot searches its own wedge of the arena, in turn.

The arena is cut into ``strategy.sectors`` wedges around the nest. A robot that asks
for a block gets the least-visited 3 x 3 block whose centre lies in its sector, and
the next time the next sector: robot i's k-th block lies in sector (i + k) mod
sectors, so the swarm spreads out at once and every robot passes over every part of
the arena. The block's centre cell is reserved, as GCFA's server does, and the reply
says which sector it is in (``reply.fields["sector"]``). No pheromones:
a robot that asks for a waypoint gets none, and a robot that lays one lays nothing.

Its own state is how many blocks each robot has had (``save``/``load``): a restarted
server goes on with each robot's next sector, not its first. ``forage_sectors.searcher``
is a brain that uses it (GCFA's brain does too).
"""

from __future__ import annotations

import math

import numpy as np

from forage_api import Param
from forage_api.server import Decision, ServerSetup, Visit

__version__ = "0.1.0"


class SectorServer:
    PARAMS = (Param("sectors", 4, "wedges of the arena around the nest, one a robot at a time", 1, 64),)

    def __init__(self, setup: ServerSetup):
        self.rng = setup.rng
        self.sectors = setup.params.sectors
        self.given: dict[int, int] = {}  # robot -> blocks it has been given

    def decide(self, visit: Visit, board) -> Decision:
        if not visit.want_block:
            return Decision()
        k = self.given.get(visit.robot_id, 0)
        self.given[visit.robot_id] = k + 1
        sector = (visit.robot_id + k) % self.sectors
        block = self._least_visited_in(board, sector)
        board.reserve((block,))
        return Decision(block=block, fields={"sector": sector})  # the brain hears which sector

    def _least_visited_in(self, board, sector: int) -> tuple[int, int]:
        counts = board.visits + board.reservations
        n = board.n
        padded = np.pad(counts, 1)  # a block at the edge counts the cells it has
        sums = sum(padded[dx : dx + n, dy : dy + n] for dx in range(3) for dy in range(3))
        ix, iy = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        angle = np.arctan2(iy + 0.5 - n / 2, ix + 0.5 - n / 2) % (2 * math.pi)
        mine = np.floor(angle / (2 * math.pi / self.sectors)).astype(int) % self.sectors == sector
        if not mine.any():  # more sectors than a small grid has cells for: all of it
            mine[:] = True
        least = sums[mine].min()
        ties = np.argwhere(mine & (sums == least))  # row-major: deterministic before the draw
        cx, cy = ties[int(self.rng.integers(len(ties)))]
        return int(cx), int(cy)

    def save(self) -> dict:
        return {"given": {str(r): k for r, k in sorted(self.given.items())}}

    def load(self, saved: dict | None) -> None:
        self.given = {int(r): int(k) for r, k in (saved or {}).get("given", {}).items()}
