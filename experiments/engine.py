"""The in-process engine: world, brains and server wired by direct calls in one loop.

Tick order (DESIGN.md, the same in the distributed lockstep run): the world
steps and wakes brains; the woken brains answer in robot-id order; the
requests stamped this tick are handled by the server in robot-id order at the
end of the tick, and their replies reach the brains at the next tick.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from central_server.server import CentralServer
from experiments.record import build_record
from experiments.seeds import FIRST_ROBOT, LAYOUT, SERVER, WORLD, streams
from protocol.scenario import Scenario
from robot_agent.registry import controller, make_brain
from world.core import World

Progress = Callable[[int, int], None]  # (tick, delivered)


class Trial:
    """One trial's parts, stepped tick by tick (``run_trial`` runs it to the end)."""

    def __init__(self, scenario: Scenario):
        controller(scenario.algorithm)  # a clear error before any work
        rngs = streams(scenario.seed, scenario.robots)
        self.scenario = scenario
        self.world = World(scenario, rngs[LAYOUT], rngs[WORLD])
        self.server = CentralServer(scenario, rngs[SERVER])
        self.brains = [make_brain(scenario, i, rngs[FIRST_ROBOT + i])
                       for i in range(scenario.robots)]
        self.dt = scenario.params.world.tick_s
        self.max_ticks = round(scenario.time_limit_s / self.dt)
        self.replies: dict[int, Any] = {}
        self.observations = self.world.observe_all()

    @property
    def finished(self) -> bool:
        return self.world.done or self.world.tick >= self.max_ticks

    def tick(self) -> None:
        """Answer this tick's wakes, serve its requests, then advance the world."""
        world, replies = self.world, self.replies
        requests = []
        for rid in sorted(self.observations):
            obs = self.observations[rid]
            if rid in replies:
                obs = obs._replace(reply=replies.pop(rid))
            cmd = self.brains[rid].step(obs)
            world.command(rid, cmd)
            if cmd.request is not None:
                requests.append(cmd.request)
        now = world.tick * self.dt
        for req in requests:  # already in robot-id order
            # at time 0 the start lattice counts as the nest (every robot decides there)
            in_nest = world.tick == 0 or world.robot_in_nest(req.robot_id)
            replies[req.robot_id] = self.server.handle(req, in_nest, now)
        self.observations = {} if self.finished else world.step()

    def record(self, wall_s: float) -> dict[str, Any]:
        w = self.world
        counters = {"wakes": w.tally.wakes, **self.server.counters}
        return build_record(self.scenario, delivery_ticks=w.tally.delivery_ticks,
                            pickup_ticks=w.tally.pickup_ticks, distance_m=float(w.distance.sum()),
                            sim_steps=w.tick, wall_s=wall_s, counters=counters,
                            harness="inprocess", oracle_s=w.oracle_s())


def run_trial(scenario: Scenario, progress: Progress | None = None,
              progress_every: int = 1600) -> dict[str, Any]:
    """Run one trial to completion (or the time limit) and return its record."""
    t0 = time.perf_counter()
    trial = Trial(scenario)
    while not trial.finished:
        trial.tick()
        if progress is not None and trial.world.tick % progress_every == 0:
            progress(trial.world.tick, trial.world.delivered)
    trial.tick()  # the last wakes (e.g. the final delivery's) are answered, as in lockstep
    return trial.record(time.perf_counter() - t0)
