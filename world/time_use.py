"""Where the robots' time goes (``world.time_use``): each robot's phase, the state its
brain last reported, tallied in the record's counters, the same in every harness and, by
the same definitions, in ARGoS (scripts/argos/README.md, docs/worlds.md):

* ``use.<phase>_s``: robot-seconds in each phase (the world's ``states``), one sample a simulated second;
  ``use.edge.<phase>_s`` of those with the body's centre within ``EDGE_M`` of the arena's
  edge or past it, and ``use.outside_s`` past the forage range (where no target may lie);
* ``finds.<phase>``: pick-ups, by the phase the robot was in when it picked;
* ``give_ups.<phase>``: a search (``spiral`` or ``searching``) left for ``returning``
  with nothing found; ``blocks_reached`` (``to_block`` to ``spiral``) and
  ``blocks_finished`` (``spiral`` to ``searching``: the block's last point, then the walk);
* ``avoids``: the ARGoS body's avoidance manoeuvres begun (docs/model.md).

O(1) a wake; the sample is one pass over the bodies a simulated second.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

EDGE_M = 1.0  # as "within 1 m of the edge" of docs/results.md's resources
SEARCHES = ("spiral", "searching")


class TimeUse:
    def __init__(self, half_m: float, forage_half_m: float, tick_s: float):
        self.every = max(1, round(1.0 / tick_s))
        self.sample_s = self.every * tick_s
        self.inner = half_m - EDGE_M
        self.forage = forage_half_m
        self.counts: Counter[str] = Counter()

    def phase(self, old: str, new: str) -> None:
        """A robot's brain answered with its state ``new``; it had reported ``old``."""
        if new == old:
            return
        if new == "returning" and old in SEARCHES:
            self.counts[f"give_ups.{old}"] += 1
        elif old == "to_block" and new == "spiral":
            self.counts["blocks_reached"] += 1
        elif old == "spiral" and new == "searching":
            self.counts["blocks_finished"] += 1

    def picked(self, phase: str) -> None:
        self.counts[f"finds.{phase or 'none'}"] += 1

    def sample(self, tick: int, z: np.ndarray, alive: np.ndarray, phases: list[str]) -> None:
        if tick % self.every:
            return
        far = np.maximum(np.abs(z.real), np.abs(z.imag))
        edge = (far > self.inner).tolist()
        outside = int(np.count_nonzero((far > self.forage) & alive))
        for rid in np.flatnonzero(alive).tolist():
            name = phases[rid] or "none"
            self.counts[f"use.{name}_s"] += self.sample_s
            if edge[rid]:
                self.counts[f"use.edge.{name}_s"] += self.sample_s
        self.counts["use.outside_s"] += outside * self.sample_s

    def counters(self, avoids: int | None) -> dict[str, float]:
        out = {k: round(v, 6) if isinstance(v, float) else v for k, v in self.counts.items()}
        if avoids is not None:
            out["avoids"] = avoids
        return dict(sorted(out.items()))
