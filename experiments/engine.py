"""The in-process engine: world, brains and server wired by direct calls in one loop.

Tick order (docs/architecture.md, the same in the distributed lockstep run): the world
steps and wakes brains; the woken brains answer in robot-id order; the
requests stamped this tick are handled by the server in robot-id order at the
end of the tick, and their replies reach the brains at the next tick.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from central_server.server import CentralServer
from protocol.exchange import FaultSchedule, arrival_tick, in_robot_order, lost_reply_tick, reply_due_tick
from protocol.judge import ask
from protocol.links import LOST, LinkLayer
from protocol.messages import ServerRequest
from protocol.record import build_record
from protocol.scenario import Scenario
from protocol.seeds import FIRST_ROBOT, LAYOUT, SERVER, WORLD, robot_rng, streams
from robot_agent.registry import check, make_brain
from world.core import World

Progress = Callable[[int, int], None]  # (tick, delivered)


class Trial:
    """One trial's parts, stepped tick by tick (``run_trial`` runs it to the end)."""

    def __init__(self, scenario: Scenario):
        self.controller = check(scenario)  # a clear error before any work
        rngs = streams(scenario)
        self.scenario = scenario
        faults = scenario.params.faults
        self.dt = scenario.params.world.tick_s
        self.links = LinkLayer(faults, scenario.seed, scenario.robots, self.dt)
        self.world = World(scenario, rngs[LAYOUT], rngs[WORLD], self.links)
        self.server = CentralServer(scenario, rngs[SERVER])
        self.brains = [make_brain(scenario, i, rngs[FIRST_ROBOT + i]) for i in range(scenario.robots)]
        self.boots = [0] * scenario.robots  # each brain's Setup.boot_id
        self.max_ticks = round(scenario.time_limit_s / self.dt)
        self.schedule = FaultSchedule.of(scenario)
        self.fault_counters: dict[str, int] = {}
        self.replies: dict[int, tuple[int, Any]] = {}  # robot -> (deliver tick, reply | LOST)
        self.requests: list[tuple[int, ServerRequest]] = []  # (tick it reaches the server, ..)
        self.observations = self.world.observe_all()

    @property
    def finished(self) -> bool:
        return self.world.done or self.world.tick >= self.max_ticks

    def tick(self) -> None:
        """Answer this tick's wakes, serve its requests, then advance the world."""
        world, replies, links = self.world, self.replies, self.links
        tick = world.tick
        for rid, obs in self.observations.items():  # the world hands them over in id order
            if rid in replies and replies[rid][0] <= obs.tick:
                reply = replies.pop(rid)[1]
                obs = obs._replace(server_lost=True) if reply is LOST else obs._replace(reply=reply)
            cmd = ask(self.brains[rid], obs, self.boots[rid], world.half)
            world.command(rid, cmd)
            if cmd.request is not None:
                delay = links.decide("uploads", rid)
                if delay is LOST or self.schedule.server_down(arrival_tick(tick, delay)):
                    replies[rid] = (lost_reply_tick(tick), LOST)
                else:
                    self.requests.append((arrival_tick(tick, delay), cmd.request))
        if self.requests:
            self._serve(tick)
        self._apply_faults()
        self.observations = {} if self.finished else world.step()

    def _serve(self, tick: int) -> None:
        """The requests reaching the server this tick, in robot-id order, at the tick's end."""
        now = tick * self.dt
        ready = in_robot_order((r for r in self.requests if r[0] <= tick), lambda r: r[1].robot_id)
        self.requests = [r for r in self.requests if r[0] > tick]
        for _, req in ready:
            truth = self.world.nest_truth(req.robot_id, self.server.cells_to_check(req))
            reply = self.server.handle(req, truth, now)
            delay = self.links.decide("assignments", req.robot_id)
            if delay is LOST:
                self.replies[req.robot_id] = (lost_reply_tick(tick), LOST)
            else:
                self.replies[req.robot_id] = (reply_due_tick(tick, delay), reply)

    def _apply_faults(self) -> None:
        """The fault plan's crashes and restarts at their ticks (the outage is in tick())."""
        s, tick = self.schedule, self.world.tick
        if tick == s.crash_tick:
            for rid in s.crashed:
                self.crash(rid)
            self.fault_counters["crashes"] = len(s.crashed)
        if tick == s.restart_tick:
            for rid in s.crashed:
                self.restart(rid)
            self.fault_counters["restarts"] = len(s.crashed)
        if tick == s.down_from:  # the server process that comes back makes fresh decisions
            for rid in range(self.scenario.robots):
                self.links.restart("assignments", rid, 1)

    def crash(self, rid: int) -> None:
        self.world.kill(rid)
        self.replies.pop(rid, None)
        self.requests = [r for r in self.requests if r[1].robot_id != rid]

    def restart(self, rid: int) -> None:
        """A new brain process takes the body over: empty memory, a new boot id."""
        sc = self.scenario
        self.brains[rid] = make_brain(sc, rid, robot_rng(sc, rid, 1), boot_id=1)
        self.boots[rid] = 1
        self.links.restart("uploads", rid, 1)
        self.world.revive(rid)

    def record(self, wall_s: float) -> dict[str, Any]:
        w = self.world
        counters = {"wakes": w.tally.wakes, **self.server.counters, **self.links.counters, **self.fault_counters}
        return build_record(
            self.scenario,
            **w.outcome(),
            wall_s=wall_s,
            counters=counters,
            harness="inprocess",
            controller=self.controller.record_fields(self.scenario),
        )


def run_trial(
    scenario: Scenario, progress: Progress | None = None, progress_every: int = 1600, trace: str | None = None
) -> dict[str, Any]:
    """Run one trial to completion (or the time limit) and return its record; ``trace``:
    also write it as ``forage up --trace`` would (experiments.trace)."""
    t0 = time.perf_counter()
    trial = Trial(scenario)
    writer = None
    if trace is not None:
        from experiments.trace import TraceWriter

        writer = TraceWriter(trial, trace)
    try:
        while not trial.finished:
            trial.tick()
            if progress is not None and trial.world.tick % progress_every == 0:
                progress(trial.world.tick, trial.world.delivered)
            if writer is not None:
                writer.tick()
        trial.tick()  # the last wakes (e.g. the final delivery's) are answered, as in lockstep
        if writer is not None:
            writer.tick(done=True)
    finally:
        if writer is not None:
            writer.close()
    return trial.record(time.perf_counter() - t0)
