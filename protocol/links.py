"""The seeded link layer: which messages are lost or late, the same in both harnesses.

Every (link family, robot) pair has its own generator, spawned from the trial's
seed, and makes two draws per message it carries; a restarted process that makes a
family's decisions starts a stream of its own (``restart``). In lockstep the distributed
run carries the same messages in the same order as the in-process engine, so
both make the same decisions: a fault plan is reproducible, and large fault
sweeps can run in-process.
"""

from __future__ import annotations

import numpy as np

from protocol.scenario import FaultParams

FAMILIES = ("observations", "commands", "uploads", "assignments")
LOST = None  # decide() returns this for a lost message


class LinkLayer:
    def __init__(
        self, faults: FaultParams, seed: int, robots: int, tick_s: float, families: tuple[str, ...] = FAMILIES
    ):
        self.tick_s = tick_s
        self.seed = seed
        self.links = {}
        root = np.random.SeedSequence([seed, 0x11AC5])  # apart from the trial's own streams
        children = root.spawn(len(FAMILIES) * robots)
        for f, family in enumerate(FAMILIES):
            loss = getattr(faults, f"{family}_loss")
            latency = getattr(faults, f"{family}_latency_s")
            jitter = getattr(faults, f"{family}_jitter_s")
            if family in families and (loss or latency or jitter):
                self.links[family] = (
                    loss,
                    latency,
                    jitter,
                    [np.random.default_rng(children[f * robots + i]) for i in range(robots)],
                )
        self.counters = {f"{family}.{what}": 0 for family in self.links for what in ("lost", "late")}

    def restart(self, family: str, robot_id: int, incarnation: int) -> None:
        """A new process that makes this family's decisions for the robot (a restarted robot
        makes its uploads', a restarted server its assignments'): its stream starts afresh,
        one of its own for each incarnation, in either harness."""
        link = self.links.get(family)
        if link is not None and incarnation > 0:
            seq = np.random.SeedSequence([self.seed, 0x11AC5, FAMILIES.index(family), robot_id, incarnation])
            link[3][robot_id] = np.random.default_rng(seq)

    def active(self, family: str) -> bool:
        return family in self.links

    def decide(self, family: str, robot_id: int) -> int | None:
        """Ticks of delay for this message, or LOST."""
        link = self.links.get(family)
        if link is None:
            return 0
        loss, latency, jitter, rngs = link
        rng = rngs[robot_id]
        lost = rng.random() < loss  # always two draws: a decision never shifts the next
        extra = rng.random() * jitter
        if lost:
            self.counters[f"{family}.lost"] += 1
            return LOST
        delay = round((latency + extra) / self.tick_s)
        if delay:
            self.counters[f"{family}.late"] += 1
        return delay
