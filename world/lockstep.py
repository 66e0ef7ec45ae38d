"""The world node's lockstep executor: the conductor's instructions carried out over Zenoh.

Mixed into ``world.node.WorldNode``, whose transport it uses: ``_put`` publishes wakes,
``_take`` hands the machine the next event of the inbox, the session queries the server
at a tick's end, and ``_telemetry`` tells the launcher the clock where a fault must land.
Each instruction of ``protocol.conductor`` has one handler here (``EXECUTES``), as the
in-process engine (``experiments.engine``) has its own by direct calls; tests/loopback.py
runs these same handlers with Zenoh swapped for direct calls to the robot and server
machines, and tests/test_loopback.py compares the two executors' records.
"""

from __future__ import annotations

import logging
import time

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
from protocol.judge import FAILED_STATE
from protocol.messages import Command
from protocol.timing import TELEMETRY_PERIOD_S

log = logging.getLogger("world")

SERVER_RETRY_S = 0.05  # between end-of-tick queries to a server that is down or restarting
# lockstep: how long a tick of the fault plan (a crash, a restart, the outage's ends) waits
# for its processes to go or come (a robot process starts in 1-3 s on two busy cores)
FAULT_HOLD_S = 30.0


class LockstepExecutor:
    def _collect(self, woken: set[int]) -> dict[int, Command]:
        """Lockstep: the answers to this tick's wakes, until the deadline; the rest stall."""
        answers: dict[int, Command] = {}
        deadline = time.perf_counter() + self.deadline_s
        pending = set(woken)
        while pending:
            left = deadline - time.perf_counter()
            if left <= 0 or not self._take(left, answers):
                break
            pending = self.machine.waiting_for(pending, answers)
        if pending:
            log.warning(
                "tick %d: no answer from robots %s in %.1f s: stalled",
                self.world.tick,
                sorted(pending),
                self.deadline_s,
            )
        self.machine.stall(pending)
        return answers

    def _end_of_tick(self, tick: int, requesters: list[int]) -> None:
        payload = self.machine.end_of_tick(tick, requesters)
        give_up = time.perf_counter() + self.server_wait_s
        while True:
            # longer than the server may wait for late requests (central_server.node)
            for reply in self.session.get(self.keys.tick, payload=payload, timeout=self.deadline_s + 2.0):
                if reply.ok is not None and self.machine.tick_done(reply.ok.payload.to_bytes(), tick):
                    return
            if time.perf_counter() > give_up:
                self.counters["server_misses"] += 1
                return
            time.sleep(SERVER_RETRY_S)
            self._drain()

    def _hold(self, done, what: str) -> None:
        deadline = time.perf_counter() + FAULT_HOLD_S
        self._telemetry(force=True)  # the launcher (or a host's agent) reads the clock here
        while not done():
            left = deadline - time.perf_counter()
            if left <= 0:
                self.counters["fault_hold_timeouts"] += 1
                log.warning("tick %d: waited %.0f s for %s; running on", self.world.tick, FAULT_HOLD_S, what)
                return
            self._take(min(left, TELEMETRY_PERIOD_S))
            self._telemetry()

    # -- lockstep: the conductor's instructions, carried out over Zenoh ------------------
    def _lockstep(self, observations) -> None:
        """Tick after tick, as protocol.conductor says, until it says Finish."""
        conductor = Conductor(self.scenario)
        self.observations = observations
        handlers = {kind: getattr(self, name) for kind, name in self.EXECUTES.items()}
        while not conductor.finished:
            todo, i = conductor.handle(TickBegins(self.world.tick)), 0
            while i < len(todo):
                event = handlers[type(todo[i])](todo[i])
                if event is not None:
                    todo += conductor.handle(event)
                i += 1

    def _on_server_down(self, step: ServerDown) -> None:
        """At the start of the outage's first tick the clock waits until the server is
        down (and at the first tick after it, until it is up): the requests lost are
        those of the ticks [down_from, down_until), as in the in-process engine."""
        self._hold(lambda: not self.machine.server_up, "the server to go down")

    def _on_server_up(self, step: ServerUp) -> None:
        self._hold(lambda: self.machine.server_up, "the server to come back")

    def _on_wake(self, step: Wake) -> Answered:
        self._drain()  # liveliness and late answers, at the tick boundary
        woken = self._publish_wakes(self.observations)
        self.answers = self._collect(woken)
        # a robot whose brain failed answers so (protocol.judge.FAILED): the conductor's to rule on
        failed = tuple(rid for rid, cmd in self.answers.items() if cmd.state == FAILED_STATE)
        failed = tuple(sorted({*failed, *self.machine.take_failed()}))  # and one that came late, after a stall
        robots = tuple(rid for rid in self.answers if rid not in failed)
        return Answered(self.world.tick, robots, failed)

    def _on_fail(self, step: Fail) -> None:
        self.world.kill(step.robot)  # its body stops for good (the robot's process reports why)

    def _on_apply(self, step: Apply) -> None:
        for rid in step.robots:
            self.world.command(rid, self.answers[rid])

    def _on_serve(self, step: Serve) -> Served:
        m = self.machine
        tick = self.world.tick
        requesters = m.requesters(tick)
        if requesters and m.server_up:  # a down server: the requests are lost
            self._end_of_tick(tick, requesters)
        m.check_conservation()
        self._telemetry()
        return Served(tick, self.world.done)

    def _on_crash(self, step: Crash) -> None:
        """At the end of the crash tick the clock waits until the crashed robots' processes
        are gone (and at the restart tick's, until they are back), as the in-process
        engine crashes and restarts them then. Without the wait a kill lands when the
        launcher next reads the clock, and a restart when the new process is up: wall
        seconds in which the world would run on."""
        boots = self.machine.boots
        self._hold(lambda: not any(r in boots for r in step.robots), "the crashed robots to go")

    def _on_restart(self, step: Restart) -> None:
        boots = self.machine.boots
        self._hold(lambda: all(r in boots for r in step.robots), "the crashed robots to restart")

    def _on_step(self, step: Step) -> None:
        self.machine.rewake_overdue(time.perf_counter())
        self.observations = self.world.step()

    def _on_finish(self, step: Finish) -> None:
        pass  # the record and the last telemetry follow (run)

    EXECUTES = {  # one handler an instruction (tests/test_conductor.py: every one has one)
        ServerDown: "_on_server_down",
        ServerUp: "_on_server_up",
        Wake: "_on_wake",
        Fail: "_on_fail",
        Apply: "_on_apply",
        Serve: "_on_serve",
        Crash: "_on_crash",
        Restart: "_on_restart",
        Step: "_on_step",
        Finish: "_on_finish",
    }
