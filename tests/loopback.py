"""The world node's executor with Zenoh taken out: a lockstep deployment in one process.

``LoopbackWorld`` is the real ``world.node.WorldNode`` (its conductor loop, its handlers,
its inbox, its machine) whose few transport methods hand the encoded payloads straight
to the real robot machines (``robot_agent.machine``) and the real server machine
(``central_server.machine``, over a real SQLite store), as the routers would; the fault
plan's process actions (a robot killed and rebooted, the server down and back over its
store) are done as the launcher does them, at the ticks the node holds its clock for.
What the node executor decides then runs in ``make check``, next to the engine's.
"""

from __future__ import annotations

import time
from pathlib import Path

from central_server import strategies
from central_server.machine import Upload, server_machine
from central_server.sqlite_store import SqliteStore
from protocol.actions import Publish, Reply, ReplyError
from protocol.exchange import FaultSchedule
from protocol.keys import Keys
from protocol.scenario import Scenario
from protocol.timing import Clock
from robot_agent.machine import RobotMachine
from robot_agent.registry import check
from world.events import CmdArrived, RobotToken, ServerToken
from world.node import WorldNode


class _Robot:
    """A robot process: its machine answering wakes, as ``robot_agent.node`` does in lockstep."""

    def __init__(self, scenario: Scenario, keys: Keys, rid: int, restarts: int):
        # a wire nonce of its own each boot, as a process draws one
        self.machine = RobotMachine(scenario, keys, rid, 1000 * (restarts + 1) + rid, restarts, 2.0, Clock.LOCKSTEP)
        self.replies: list[tuple[bool, object]] | None = None  # to the request out

    def wake(self, payload: bytes) -> list:
        m = self.machine
        fields = m.valid_wake(payload)
        if fields is None:
            return []
        if m.awaiting_reply(fields["sent_tick"]):
            m.took(m.outstanding, self._receive())
        return m.answer(fields, self_woken=False)

    def _receive(self):
        for ok, got in self.replies or ():
            due = self.machine.reply_ok(got) if ok else self.machine.reply_error(got)
            if due is not None:
                return due
        return 0, None


class LoopbackWorld(WorldNode):
    def __init__(self, scenario: Scenario, db: Path):
        self.robots: dict[int, _Robot] = {}
        self.db, self.server = db, None
        plugins = {**check(scenario).record_fields(scenario), **strategies.check(scenario).record_fields(scenario)}
        super().__init__(None, Keys("loopback"), scenario, Clock.LOCKSTEP, controller=plugins)  # as the launcher
        self.wake_of = {self.keys.wake(i): i for i in range(scenario.robots)}
        self.schedule = FaultSchedule.of(scenario)
        for rid in range(scenario.robots):
            self._boot(rid, 0)
        self._server_up()

    # -- what the launcher does --------------------------------------------------------
    def _boot(self, rid: int, restarts: int) -> None:
        robot = self.robots[rid] = _Robot(self.scenario, self.keys, rid, restarts)
        self.inbox.put(RobotToken(self.keys.alive_robot(rid, robot.machine.boot_id), True))

    def _kill(self, rid: int) -> None:
        robot = self.robots.pop(rid)
        self.inbox.put(RobotToken(self.keys.alive_robot(rid, robot.machine.boot_id), False))

    def _server_up(self) -> None:
        sc = self.scenario
        self.server = server_machine(
            self.scenario,
            self.keys,
            SqliteStore(str(self.db), f"{sc.hash()}/{sc.seed}", sc.params.pheromone.max_waypoints),
        )
        self.inbox.put(ServerToken(True))

    def _server_down(self) -> None:
        self.server.core.store.close()
        self.server = None
        self.inbox.put(ServerToken(False))

    def _on_server_down(self, step) -> None:
        self._server_down()
        super()._on_server_down(step)

    def _on_server_up(self, step) -> None:
        self._server_up()
        super()._on_server_up(step)

    def _on_crash(self, step) -> None:
        for rid in step.robots:
            self._kill(rid)
        super()._on_crash(step)

    def _on_restart(self, step) -> None:
        for rid in step.robots:
            self._boot(rid, 1)
        super()._on_restart(step)

    # -- what the routers carry ----------------------------------------------------------
    def _declare(self) -> None:
        pass

    def close(self) -> None:
        if self.server is not None:
            self.server.core.store.close()

    def _put(self, actions) -> None:
        for action in actions:
            rid = self.wake_of.get(action.key)
            robot = self.robots.get(rid) if rid is not None else None
            if robot is None:
                continue  # telemetry, or a robot whose process is gone
            for out in robot.wake(action.payload):
                if isinstance(out, Publish):
                    self.inbox.put(CmdArrived(out.key, out.payload, time.perf_counter()))
                else:
                    robot.replies = []  # a down server answers nothing: the query ends empty
                    if self.server is not None:
                        upload = Upload(robot.replies, self.keys.upload(rid), out.payload)
                        self._deliver(self.server.keep(upload, time.perf_counter()))

    def _deliver(self, actions) -> None:
        for a in actions:
            if isinstance(a, Reply):
                a.to.append((True, a.payload))
            elif isinstance(a, ReplyError):
                a.to.append((False, a.text))

    def _end_of_tick(self, tick: int, requesters: list[int]) -> None:
        payload = self.machine.end_of_tick(tick, requesters)
        server, asked = self.server, []
        fields = server.tick_end(asked, payload)
        if not isinstance(fields, dict):
            raise AssertionError(f"the server refused the world's end of tick {tick}: {fields}")
        passed = {}
        for query in server.cells_queries(fields):
            passed.update(server.truth(self.machine.truth(query)))
        self._deliver(server.finish_tick(asked, fields, passed or None))
        if not any(ok and self.machine.tick_done(got, tick) for ok, got in asked):
            self.counters["server_misses"] += 1
