"""A brain for sector assignment: it searches the block the server gives it and tells the
dashboard which sector that block is in.

In the nest it uploads the places it searched since its last upload (so the server's
grid learns them) and asks for a block; it drives to the block's centre cell, walks at
random within the block, sensing at every search gate, carries a find home, and comes
home after ``plugin.search_s`` without one. Its state names the sector of its block
(``sector-2``), which the sector server says in the reply's fields.
"""

from __future__ import annotations

import math

import forage_api as api

ASKING, TRAVELLING, SEARCHING, HOMING = "asking", "travelling", "searching", "homing"
KEEP = 8  # positions held for upload at most


class SectorSearcher(api.Controller):
    PARAMS = (
        api.Param("search_s", 120.0, "how long it searches a block without a find", 10.0, 3600.0),
        api.Param("step_m", 0.5, "the longest step of the walk in the block", 0.05, 5.0),
    )

    def __init__(self, setup: api.Setup):
        super().__init__(setup)
        self.state, self.label = ASKING, ASKING
        self.block: api.Point = (0.0, 0.0)  # the centre of the block's centre cell
        self.target: api.Point = (0.0, 0.0)
        self.until = 0  # the tick its search of the block ends
        self.searched: list[api.Point] = []  # where it searched, for the next upload
        self.batch: tuple[api.Point, ...] = ()  # the upload in flight, sent again until stored
        self.batch_trip = 0

    @property
    def queue_fill(self) -> int:
        return len(self.searched)

    def step(self, obs: api.Observation) -> api.Command:
        if self.state == ASKING:
            return self._asking(obs)
        if self.state == HOMING or obs.picked_up:
            return self._homing(obs)
        if self.state == TRAVELLING and not obs.arrived:
            return self._go(obs, self.target, sense=False)
        if obs.tick >= self.until:  # nothing found in time: home for another block
            return self._homing(obs)
        if obs.arrived or self.state == TRAVELLING:
            self.state = SEARCHING
            if len(self.searched) < KEEP:
                self.searched.append((obs.x, obs.y))
            self.target = self._step_in_block(obs)
        return self._go(obs, self.target, sense=True)

    def _asking(self, obs: api.Observation) -> api.Command:
        reply = obs.reply
        if reply is None and not obs.server_lost:
            if not self.batch and self.searched:
                self.batch, self.batch_trip, self.searched = tuple(self.searched), self.trip + 1, []
            fresh = not self.batch or self.batch_trip == self.trip + 1
            request = self.request(new_trip=fresh, batch=self.batch, want_block=True)
            return api.Command(None, obs.tick + 1, state=ASKING, request=request)
        if reply is not None and reply.acked:
            self.batch = ()  # stored: the next upload holds what it searches next
        if reply is None or reply.block is None:  # no block: a walk from the nest
            self.block, self.label = self._step_in_block(obs), "no-block"
        else:
            w = self.world
            ix, iy = reply.block
            self.block = (-w.arena_m / 2 + (ix + 0.5) * w.cell_m, -w.arena_m / 2 + (iy + 0.5) * w.cell_m)
            self.label = f"sector-{reply.fields.get('sector', '?')}"
        self.state, self.target = TRAVELLING, self.clamp(*self.block)
        self.until = obs.tick + round(self.params.search_s / self.world.tick_s)
        return self._go(obs, self.target, sense=False)

    def _homing(self, obs: api.Observation) -> api.Command:
        if obs.in_nest:
            self.state = ASKING
            return self._asking(obs._replace(reply=None, server_lost=False))
        self.state = HOMING
        return api.Command((0.0, 0.0), api.NEVER, state=HOMING)

    def _step_in_block(self, obs: api.Observation) -> api.Point:
        """A random step that stays within 1.5 cells of the block's centre."""
        a, r = self.rng.uniform(-math.pi, math.pi), self.rng.uniform(0.05, self.params.step_m)
        x, y = obs.x + r * math.cos(a), obs.y + r * math.sin(a)
        reach = 1.5 * self.world.cell_m
        bx, by = self.block
        return self.clamp(min(max(x, bx - reach), bx + reach), min(max(y, by - reach), by + reach))

    def _go(self, obs: api.Observation, target: api.Point, sense: bool) -> api.Command:
        wake = (
            obs.tick + self.world.gate_ticks if sense else max(self.until, obs.tick + 1)
        )  # travel: until its time is up
        state = self.label if self.state == SEARCHING else self.state
        return api.Command(target, wake, tolerance_m=self.world.arrival_m, sense=sense, state=state[:32])
