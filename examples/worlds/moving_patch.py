"""A world hook that moves a patch of resources every few hundred seconds: the resources
still out are taken away and as many are laid in a square patch somewhere else, drawn
from the hook's own stream. It records where the patch lies and how many of it are left.

    forage sim --scenario examples/worlds/moving_patch.toml   (from the project's root)
"""

from __future__ import annotations

import math

from forage_api import Param
from forage_api.world import HookSetup, WorldState

SPACING_M = 0.15  # the patch's lattice, as a clustered layout's


class MovingPatch:
    PARAMS = (
        Param("every_s", 300.0, "the patch moves every this many simulated seconds", lo=1.0, hi=1e6),
        Param("margin_m", 1.0, "the patch's centre keeps this far from the nest and the forage edge", lo=0.0, hi=10.0),
    )

    def __init__(self, setup: HookSetup):
        self.rng, self.world, self.p = setup.rng, setup.world, setup.params
        self.every = max(1, round(self.p.every_s / self.world.tick_s))
        self.centre = (0.0, 0.0)

    def start(self, state: WorldState) -> None:
        self._move(state)

    def tick(self, state: WorldState) -> None:
        if state.tick % self.every == 0:
            self._move(state)
        state.measure("patch_x", self.centre[0])
        state.measure("patch_y", self.centre[1])
        state.measure("left", len(state.slots))

    def _move(self, state: WorldState) -> None:
        count = len(state.slots)
        for slot in state.slots.tolist():
            state.remove(int(slot))
        side = math.ceil(math.sqrt(count)) if count else 0
        reach = self.world.forage_m - self.p.margin_m - side * SPACING_M
        while True:  # a centre clear of the nest, inside the forage range
            x, y = (float(v) for v in self.rng.uniform(-reach, reach, size=2))
            if math.hypot(x, y) > self.p.margin_m + side * SPACING_M:
                break
        self.centre = (round(x, 3), round(y, 3))
        for k in range(count):
            state.add(x + (k % side - (side - 1) / 2) * SPACING_M, y + (k // side - (side - 1) / 2) * SPACING_M)
