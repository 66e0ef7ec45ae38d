"""The in-process engine: world, brains and server wired by direct calls in one loop.

The tick is the conductor's (protocol/conductor.py, docs/architecture.md), the same one
the world node runs in a lockstep deployment: this engine carries out its instructions
by direct calls. The world steps and wakes brains; the woken brains answer, applied in
robot-id order; the requests stamped this tick are handled by the server in robot-id
order at the end of the tick, and their replies reach the brains at the next tick.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from central_server import strategies
from central_server.server import CentralServer
from protocol.conductor import (
    Answered,
    Apply,
    Conductor,
    Crash,
    Fail,
    Finish,
    Restart,
    Serve,
    Served,
    ServerDown,
    ServerUp,
    Step,
    TickBegins,
    Wake,
)
from protocol.exchange import arrival_tick, in_robot_order, lost_reply_tick, reply_due_tick
from protocol.judge import BrainFault, Judge
from protocol.links import LOST, LinkLayer
from protocol.messages import Command, ServerRequest
from protocol.record import build_record
from protocol.scenario import Scenario
from protocol.seeds import FIRST_ROBOT, LAYOUT, SERVER, WORLD, robot_rng, streams
from robot_agent.registry import check, make_brain
from world import hooks
from world.core import World

Progress = Callable[[int, int], None]  # (tick, delivered)


class Trial:
    """One trial's parts, stepped tick by tick (``run_trial`` runs it to the end): the
    conductor's instructions carried out by direct calls."""

    EXECUTES = {  # one handler an instruction (tests/test_conductor.py: every one has one)
        Wake: "_on_wake",
        Fail: "_on_fail",
        Apply: "_on_apply",
        Serve: "_on_serve",
        Crash: "_on_crash",
        Restart: "_on_restart",
        ServerDown: "_on_serverdown",
        ServerUp: "_on_serverup",
        Step: "_on_step",
        Finish: "_on_finish",
    }

    def __init__(self, scenario: Scenario):
        self.controller = check(scenario)  # a clear error before any work
        self.strategy = strategies.check(scenario)
        hooks.check(scenario)
        rngs = streams(scenario)
        self.scenario = scenario
        faults = scenario.params.faults
        self.dt = scenario.params.world.tick_s
        self.links = LinkLayer(faults, scenario.seed, scenario.robots, self.dt)
        self.world = World(scenario, rngs[LAYOUT], rngs[WORLD], self.links)
        self.server = CentralServer(scenario, rngs[SERVER])
        self.brains = [make_brain(scenario, i, rngs[FIRST_ROBOT + i]) for i in range(scenario.robots)]
        self.judges = [Judge(scenario, 0) for _ in range(scenario.robots)]  # of each brain's boot
        self.conductor = Conductor(scenario)
        self.fault_counters: dict[str, int] = {}
        self.replies: dict[int, tuple[int, Any]] = {}  # robot -> (deliver tick, reply | LOST)
        self.requests: list[tuple[int, ServerRequest]] = []  # (tick it reaches the server, ..)
        self.answers: dict[int, Command] = {}  # this tick's, by robot
        self.brain_faults: list[dict[str, Any]] = []  # the judge's verdicts: robot, boot, tick, kind, cause
        self.observations = self.world.observe_all()
        self._handlers = {kind: getattr(self, name) for kind, name in self.EXECUTES.items()}

    @property
    def finished(self) -> bool:
        return self.conductor.finished

    def tick(self) -> None:
        """One tick: the conductor's instructions for it, each carried out here."""
        handle, do = self.conductor.handle, self._handlers
        todo, i = handle(TickBegins(self.world.tick)), 0
        while i < len(todo):
            step = todo[i]
            event = do[type(step)](step)
            if event is not None:
                todo += handle(event)
            i += 1

    def _on_wake(self, step: Wake) -> Answered:
        return self._wake(self.world.tick)

    def _on_apply(self, step: Apply) -> None:
        self._apply(step.tick, step.robots)

    def _on_serve(self, step: Serve) -> Served:
        tick = self.world.tick
        if self.requests:
            self._serve(tick)
        return Served(tick, self.world.done)

    def _on_crash(self, step: Crash) -> None:
        for rid in step.robots:
            self.crash(rid)
        self.fault_counters["crashes"] = len(step.robots)

    def _on_restart(self, step: Restart) -> None:
        for rid in step.robots:
            self.restart(rid)
        self.fault_counters["restarts"] = len(step.robots)

    def _on_serverdown(self, step: ServerDown) -> None:
        for rid in range(self.scenario.robots):  # the server that comes back makes fresh decisions
            self.links.restart("assignments", rid, 1)

    def _on_serverup(self, step: ServerUp) -> None:
        pass  # the outage's end is in its rule (Conductor.lost_to_outage)

    def _on_step(self, step: Step) -> None:
        self.observations = self.world.step()

    def _on_finish(self, step: Finish) -> None:
        self.observations = {}

    def _wake(self, tick: int) -> Answered:
        """The woken brains' answers, each judged, with the replies due to them attached; a
        brain the judge faults is named in the event, its verdict kept for the record."""
        if not self.observations:  # three ticks in four wake nobody
            self.answers = {}
            return Answered(tick, (), ())
        replies, self.answers, failed = self.replies, {}, []
        for rid, obs in self.observations.items():  # the world hands them over in id order
            if rid in replies and replies[rid][0] <= obs.tick:
                reply = replies.pop(rid)[1]
                obs = obs._replace(server_lost=True) if reply is LOST else obs._replace(reply=reply)
            try:
                self.answers[rid] = self.judges[rid].ask(self.brains[rid], obs)
            except BrainFault as fault:
                self.brain_faults.append(fault.as_row())
                failed.append(rid)
        return Answered(tick, tuple(self.answers), tuple(failed))

    def _on_fail(self, step: Fail) -> None:
        self.crash(step.robot)  # its body stops for good: no brain will answer for it

    def _apply(self, tick: int, robots: tuple[int, ...]) -> None:
        """Each answer to its body, and its request on its way (lost, or swallowed by the
        outage, its robot hears nothing when the reply would be due)."""
        for rid in robots:
            cmd = self.answers[rid]
            self.world.command(rid, cmd)
            if cmd.request is not None:
                delay = self.links.decide("uploads", rid)
                if delay is LOST or self.conductor.lost_to_outage(arrival_tick(tick, delay)):
                    self.replies[rid] = (lost_reply_tick(tick), LOST)
                else:
                    self.requests.append((arrival_tick(tick, delay), cmd.request))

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

    def crash(self, rid: int) -> None:
        self.world.kill(rid)
        self.replies.pop(rid, None)
        self.requests = [r for r in self.requests if r[1].robot_id != rid]

    def restart(self, rid: int) -> None:
        """A new brain process takes the body over: empty memory, a new boot id."""
        sc = self.scenario
        self.brains[rid] = make_brain(sc, rid, robot_rng(sc, rid, 1), boot_id=1)
        self.judges[rid] = Judge(sc, 1)
        self.links.restart("uploads", rid, 1)
        self.world.revive(rid)

    def record(self, wall_s: float) -> dict[str, Any]:
        w = self.world
        counters = {"wakes": w.tally.wakes, **self.server.counters, **self.links.counters, **self.fault_counters}
        record = build_record(
            self.scenario,
            **w.outcome(),
            wall_s=wall_s,
            counters=counters,
            harness="inprocess",
            controller={**self.controller.record_fields(self.scenario), **self.strategy.record_fields(self.scenario)},
        )
        if self.brain_faults:  # only then: a record without one is as it always was
            record["brain_faults"] = list(self.brain_faults)
        return record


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
        while not trial.finished:  # the last tick's wakes (the final delivery's) answered too
            trial.tick()
            if progress is not None and trial.world.tick % progress_every == 0:
                progress(trial.world.tick, trial.world.delivered)
            if writer is not None and not trial.finished:
                writer.tick()
        if writer is not None:
            writer.tick(done=True)
    finally:
        if writer is not None:
            writer.close()
    return trial.record(time.perf_counter() - t0)
