"""The server's board: the visitation grid and the pheromone waypoints, kept by the server.

Every strategy works on it through ``forage_api.server.Board``; the server adds the
visits it verified, the strategy lays and reserves, and what one request changed is
taken (``take``) into the store's ``Change`` with its reply. Kept by the server, not
by a strategy, so that the store, the audit and the dashboard read one board whatever
the strategy.
"""

from __future__ import annotations

import numpy as np

from central_server.grid import VisitationGrid, select_block
from central_server.pheromones import Pheromones, Waypoint
from protocol.obstacles import covered_cells
from protocol.scenario import Scenario


class Board(VisitationGrid):
    def __init__(self, scenario: Scenario):
        super().__init__(scenario.arena_m, scenario.cell_m)
        p = scenario.params
        self.pheromones = Pheromones(p.cpfa.pheromone_decay, p.pheromone.min_weight, p.pheromone.max_waypoints)
        self._reserved: list[tuple[int, int]] = []  # of the request at hand
        self._laid: Waypoint | None = None
        self.covered = covered_cells(scenario.shapes, scenario.arena_m, scenario.cell_m)  # [ix, iy]

    def centre_of(self, cell: tuple[int, int]) -> tuple[float, float]:
        h = self.arena_m / 2
        return -h + (cell[0] + 0.5) * self.cell_m, -h + (cell[1] + 0.5) * self.cell_m

    def reserve(self, cells) -> None:
        for ix, iy in cells:
            self.reservations[ix, iy] += 1
            self._reserved.append((int(ix), int(iy)))

    def least_visited_block(self, side: int, rng: np.random.Generator, near_first: bool = False) -> tuple[int, int]:
        return select_block(self, side, rng, near_first, self.covered)

    def lay(self, x: float, y: float, now_s: float) -> None:
        self.pheromones.lay(x, y, now_s)
        self._laid = self.pheromones.waypoints[-1]

    def choose_waypoint(self, now_s: float, rng: np.random.Generator) -> tuple[float, float] | None:
        return self.pheromones.choose(now_s, rng)

    def take(self) -> tuple[tuple[tuple[int, int], ...], Waypoint | None]:
        """(the cells reserved, the waypoint laid) since the last ``take``: one request's."""
        out = (tuple(self._reserved), self._laid)
        self._reserved, self._laid = [], None
        return out
