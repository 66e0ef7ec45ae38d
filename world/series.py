"""Measures over time (``world.sample_s``): the world's reporters sampled every so many
simulated seconds, from its own clock, the same in every harness, and at the trial's end.

Each sample is one row: ``time_s``; ``delivered`` (so far), ``out`` (resources in the
arena), ``carrying`` and ``alive`` (robots: a crash in force shows here); with a server
outage in the fault plan, ``server_down`` (1 while it is in force); ``state.<name>``, the robots in each state
their brains last reported; ``coverage``, the share of grid cells a body has stood in
since time 0; ``wakes`` (observations sent so far) and, with link faults, the link
layer's observations and commands lost so far (``lost.<family>``); and each measure a world hook recorded
(``hook.<name>``, its latest value); and ``deliveries``, each delivery since the last
sample as ``[time_s, robot, boot, x, y]`` (the record's ``deliveries``, where the
resource lay). At most ``MAX_SAMPLES`` rows: the interval is the scenario's, so the bound
is the time limit's.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from protocol.exchange import FaultSchedule

MAX_SAMPLES = 100_000


class Sampler:
    def __init__(self, every_s: float, tick_s: float, cells: int, faults: FaultSchedule | None = None):
        self.every = max(1, round(every_s / tick_s))
        self.faults = faults  # the fault plan in ticks: the outage in force at a sample
        self.tick_s = tick_s
        self.cells = cells
        self.seen: set[int] = set()  # grid cells a body has stood in
        self.rows: list[dict[str, Any]] = []
        self.told = 0  # deliveries already in a sample

    def due(self, tick: int) -> bool:
        return tick % self.every == 0 and len(self.rows) < MAX_SAMPLES

    def last(self, world, measures: dict[str, float]) -> None:
        """The trial's end, sampled too (once) if it fell between two samples."""
        if not self.rows or self.rows[-1]["time_s"] != round(world.tick * self.tick_s, 6):
            self.sample(world, measures)

    def sample(self, world, measures: dict[str, float]) -> None:
        w = world
        with w.trails.lock:
            w.trails._take_in()
            for left in w.trails.left:
                self.seen.update(left)
            self.seen.update(w.trails.cell.tolist())
        row: dict[str, Any] = {
            "time_s": round(w.tick * self.tick_s, 6),
            "delivered": w.delivered,
            "out": int(np.count_nonzero(w.in_arena)),
            "carrying": int(np.count_nonzero(w.carried)),
            "alive": int(np.count_nonzero(w.alive)),
            "coverage": round(len(self.seen) / self.cells, 6),
            "wakes": w.tally.wakes,
        }
        if self.faults is not None:
            row["server_down"] = int(self.faults.server_down(w.tick))
        row.update({f"state.{s or 'none'}": n for s, n in sorted(Counter(w.states).items())})
        if w.links is not None:  # the world's own families: the same in every harness
            row.update({f"lost.{f}": w.links.counters.get(f"{f}.lost", 0) for f in ("observations", "commands")})
        row.update({f"hook.{k}": v for k, v in sorted(measures.items())})
        t = w.tally
        new = range(self.told, len(t.delivery_ticks))
        row["deliveries"] = [
            [round(t.delivery_ticks[k] * self.tick_s, 6), t.delivery_robots[k], t.delivery_boots[k]]
            + [round(t.delivery_from[k].real, 6), round(t.delivery_from[k].imag, 6)]
            for k in new
        ]
        self.told = len(t.delivery_ticks)
        self.rows.append(row)
