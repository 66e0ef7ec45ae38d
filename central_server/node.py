"""The server node: the server's state machine (``central_server.machine``) behind a
Zenoh queryable.

Robots query ``server/upload``; a reply is sent only after the request was
stored in SQLite. In ``lockstep`` requests wait for the world's end of tick
(``server/tick``) and are handled in robot-id order with the world's in-nest
truth it carries; in ``paced`` each request is handled as it comes, after
asking the world (``world/truth``) whether the robot stands in the nest. In both
clocks a request naming positions is checked against the world's answer of
when its body last stood in their cells (lockstep asks it at the tick's end,
while the world waits for that tick to be done). The
requests at hand are handled together: one round trip to the world for all
their truths, one SQLite commit (group commit) before any reply. The machine
decides what each reply is; this shell holds the session and the inbox. Zenoh
callbacks only queue; the machine runs on the main thread.
"""

from __future__ import annotations

import logging
import queue
import time
from collections.abc import Iterable
from typing import Any

import zenoh

from central_server.machine import Upload, server_machine
from central_server.sqlite_store import SqliteStore
from protocol import codec
from protocol.actions import Action, Publish, Reply
from protocol.keys import Keys
from protocol.messages import NestTruth
from protocol.process import settle_heap
from protocol.scenario import Scenario
from protocol.session import direct, undeclare
from protocol.timing import FRAME_EVERY_S, GRID_PERIOD_S, REQUEST_WAIT_S, TRUTH_TIMEOUT_S, WORLD_GRACE_S, Clock

log = logging.getLogger("server")
IDLE_S = 0.5  # the main loop's longest wait for an event


class ServerNode:
    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        scenario: Scenario,
        db_path: str,
        clock: Clock,
        world_grace_s: float = WORLD_GRACE_S,
        frames_by_sim_time: bool = False,
    ):
        self.session = session
        self.keys = keys
        self.clock = Clock(clock)
        self.store = SqliteStore(
            db_path, scenario.hash() + f"/{scenario.seed}", scenario.params.pheromone.max_waypoints
        )
        self.machine = server_machine(scenario, keys, self.store, world_grace_s)
        self.core = self.machine.core
        self.inbox: queue.Queue = queue.Queue()
        self.last_grid = 0.0
        # a trace's grid each simulated second (lockstep, when one is recorded): else at the wall rate
        self.frames_by_sim_time = frames_by_sim_time
        self.last_grid_tick, self.frame_ticks = -(10**9), max(1, round(FRAME_EVERY_S / scenario.params.world.tick_s))
        s = session
        self.token = s.liveliness().declare_token(keys.alive_server)
        self.grid_pub = s.declare_publisher(keys.grid)
        self.upload_q = s.declare_queryable(keys.upload_all, direct(lambda q: self.inbox.put(("upload", q))))
        self.tick_q = s.declare_queryable(keys.tick, direct(lambda q: self.inbox.put(("tick", q))))
        self.world_sub = s.liveliness().declare_subscriber(
            keys.alive_world, lambda sm: self.inbox.put(("world", sm.kind == zenoh.SampleKind.PUT)), history=True
        )

    def close(self) -> None:
        undeclare(self.upload_q, self.tick_q, self.world_sub, self.grid_pub, self.token)
        self.store.close()

    @property
    def counters(self) -> dict[str, int]:
        return self.machine.counters

    def _do(self, actions: Iterable[Action]) -> None:
        for a in actions:
            if isinstance(a, Publish):
                self.grid_pub.put(a.payload)
            elif isinstance(a, Reply):
                a.to.reply(a.to.key_expr, a.payload)
            else:
                a.to.reply_err(a.text.encode())

    # -- paced ------------------------------------------------------------------------
    def _on_uploads_paced(self, queries: list[zenoh.Query]) -> None:
        """Paced: answer each request as it comes, with the world's truth of that moment
        (one truth query for every request at hand)."""
        asked, errors = self.machine.check_all([_upload(q) for q in queries])
        self._do(errors)
        if asked:
            self._do(self.machine.answer_paced(asked, self._truth(self.machine.truth_queries(asked))))

    def _truth(self, queries: list[bytes]) -> dict[int, tuple[NestTruth, int]]:
        """The world's answers to the queries, merged (a robot it did not answer for is
        not in the nest)."""
        truth: dict[int, tuple[NestTruth, int]] = {}
        for payload in queries:
            for reply in self.session.get(self.keys.truth, payload=payload, timeout=TRUTH_TIMEOUT_S):
                if reply.ok is not None:
                    try:
                        truth.update(self.machine.truth(reply.ok.payload.to_bytes()))
                        break
                    except codec.ProtocolError:
                        continue
        return truth

    # -- lockstep -----------------------------------------------------------------------
    def _on_tick(self, query: zenoh.Query) -> None:
        fields = self.machine.tick_end(query, _payload(query))
        if not isinstance(fields, dict):
            self._do([fields])
            return
        deadline = time.perf_counter() + REQUEST_WAIT_S
        while not self.machine.has_all(fields) and time.perf_counter() < deadline:
            try:  # the robots' requests may still be on their way
                self._dispatch(self.inbox.get(timeout=max(0.0, deadline - time.perf_counter())))
            except queue.Empty:
                break
        cells = self.machine.cells_queries(fields)
        passed = self._truth(cells) if cells else None
        self._do(self.machine.finish_tick(query, fields, passed))
        if self.frames_by_sim_time and fields["tick"] - self.last_grid_tick >= self.frame_ticks:
            self.last_grid_tick = fields["tick"]
            self._publish_grid(force=True)

    def _publish_grid(self, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self.last_grid < GRID_PERIOD_S:
            return
        self.last_grid = now
        self._do([self.machine.grid()])

    # -- the loop -----------------------------------------------------------------------
    def _dispatch_all(self, first: tuple[str, Any]) -> None:
        """``first`` and, paced, whatever else is queued now, the uploads as one batch.
        (Lockstep, one at a time: a tick's handling takes its requests from the inbox.)"""
        items = [first]
        while self.clock == Clock.PACED and len(items) < self.machine.max_pending:
            try:
                items.append(self.inbox.get_nowait())
            except queue.Empty:
                break
        uploads = [obj for kind, obj in items if kind == "upload"]
        if self.clock == Clock.PACED and uploads:
            items = [it for it in items if it[0] != "upload"] + [("uploads", uploads)]
        for item in items:
            self._dispatch(item)

    def _dispatch(self, item: tuple[str, Any]) -> None:
        try:
            self._route(item)
        except MemoryError:  # a payload too big to copy: counted, and the server goes on
            self.core.counters["memory_errors"] += 1
        except Exception:  # the contract: bad input never crashes the server; count it
            self.core.counters["internal_errors"] += 1
            log.exception("while handling %s", item[0])

    def _route(self, item: tuple[str, Any]) -> None:
        kind, obj = item
        if kind == "upload" and self.clock == Clock.PACED:
            self._on_uploads_paced([obj])
        elif kind == "upload":
            self._do(self.machine.keep(_upload(obj), time.perf_counter()))
        elif kind == "uploads":
            self._on_uploads_paced(obj)
        elif kind == "tick":
            self._on_tick(obj)
        elif kind == "world":
            self.machine.world_seen(obj, time.perf_counter())

    def serve(self) -> None:
        """Serve until the world has gone away for good."""
        settle_heap()
        while not self.machine.world_gone(time.perf_counter()):
            try:
                self._dispatch_all(self.inbox.get(timeout=IDLE_S))
            except queue.Empty:
                pass
            self._do(self.machine.expire(time.perf_counter()))
            self._publish_grid()
        self._publish_grid(force=True)


def _payload(query: zenoh.Query) -> bytes:
    """A query's payload; a query without one reads as empty (and fails validation)."""
    return query.payload.to_bytes() if query.payload is not None else b""


def _upload(query: zenoh.Query) -> Upload:
    return Upload(query, str(query.key_expr), _payload(query))
