"""The server node: the server core behind a Zenoh queryable.

Robots query ``server/upload``; a reply is sent only after the request was
stored in SQLite. In ``lockstep`` requests wait for the world's end of tick
(``server/tick``) and are handled in robot-id order with the world's in-nest
truth it carries; in ``paced`` each request is handled as it comes, after
asking the world (``world/truth``) whether the robot stands in the nest. The
requests at hand are handled together: one round trip to the world for all
their truths, one SQLite commit (group commit) before any reply. Zenoh
callbacks only queue; the core runs on the main thread.
"""

from __future__ import annotations

import logging
import queue
import time
from typing import Any

import numpy as np
import zenoh

from central_server.server import CentralServer
from central_server.sqlite_store import SqliteStore
from protocol import codec
from protocol.exchange import in_robot_order, reply_due_tick
from protocol.keys import Keys
from protocol.links import LOST, LinkLayer
from protocol.messages import ServerRequest
from protocol.process import settle_heap
from protocol.rejections import Rejections
from protocol.scenario import Scenario
from protocol.seeds import SERVER, streams
from protocol.session import direct
from protocol.timing import (
    GRID_PERIOD_S,
    PENDING_MAX_AGE_S,
    REQUEST_WAIT_S,
    TRUTH_TIMEOUT_S,
    WORLD_GRACE_S,
    Clock,
)

log = logging.getLogger("server")


class ServerNode:
    def __init__(self, session: zenoh.Session, keys: Keys, scenario: Scenario, db_path: str, clock: str):
        self.session = session
        self.keys = keys
        self.clock = clock
        self.store = SqliteStore(
            db_path, scenario.hash() + f"/{scenario.seed}", scenario.params.pheromone.max_waypoints
        )
        # a restarted server cannot know how far its stream had got: it takes a fresh one
        rng = streams(scenario.seed, scenario.robots)[SERVER]
        self.core = CentralServer(scenario, rng, self.store)
        self.links = LinkLayer(
            scenario.params.faults, scenario.seed, scenario.robots, scenario.params.world.tick_s, ("assignments",)
        )
        restarted = self.core.last_upload or self.core.grid.counts.any()
        if restarted:
            self.core.rng = np.random.default_rng([scenario.seed, int(time.time_ns() % 2**32)])
        self.inbox: queue.Queue = queue.Queue()
        self.rejections = Rejections(log)
        # lockstep: requests waiting for the world's end of tick, by (robot, boot, tick)
        self.pending: dict[tuple[int, int, int], tuple[zenoh.Query, ServerRequest, float]] = {}
        self.max_pending = 4 * scenario.robots + 16  # bounded, whatever a hostile client sends
        self.last_tick = -1
        self.world_gone_since: float | None = None
        self.last_grid = 0.0
        s = session
        self.token = s.liveliness().declare_token(keys.alive_server)
        self.grid_pub = s.declare_publisher(keys.grid)
        self.upload_q = s.declare_queryable(keys.upload_all, direct(lambda q: self.inbox.put(("upload", q))))
        self.tick_q = s.declare_queryable(keys.tick, direct(lambda q: self.inbox.put(("tick", q))))
        self.world_sub = s.liveliness().declare_subscriber(
            keys.alive_world, lambda sm: self.inbox.put(("world", sm.kind)), history=True
        )

    def close(self) -> None:
        for ent in (self.upload_q, self.tick_q, self.world_sub, self.grid_pub, self.token):
            try:
                ent.undeclare()
            except Exception:
                pass
        self.store.close()

    @property
    def counters(self) -> dict[str, int]:
        return {**self.core.counters, **self.links.counters}

    def _reject(self, query: zenoh.Query, reason: str, text: str) -> None:
        self.core.counters["rejected"] += 1
        self.core.counters[f"rejected.{reason}"] += 1
        if not text.startswith(reason):
            text = f"{reason}: {text}"
        self.rejections.note(reason, text)
        query.reply_err(text.encode())

    def _request(self, query: zenoh.Query) -> tuple[ServerRequest, int] | None:
        """The request a query carries and its tick; None after a clear error reply. A
        request must come on its own robot's key (the router lets robot r query only
        server/upload/r, so the key says who sent it)."""
        try:
            fields = codec.decode("request", _payload(query))
            if self.keys.uploader_of(query.key_expr) != fields["robot_id"]:
                raise codec.ProtocolError("impostor", f"a request of robot {fields['robot_id']} on {query.key_expr}")
        except codec.ProtocolError as exc:
            self._reject(query, exc.reason, str(exc))
            return None
        except ValueError:
            self._reject(query, "impostor", f"no robot id in {query.key_expr}")
            return None
        return codec.as_message(ServerRequest, fields), fields["tick"]

    def _on_upload(self, query: zenoh.Query) -> None:
        """Lockstep: keep the request until the world's end of its tick."""
        got = self._request(query)
        if got is None:
            return
        req, tick = got
        key = (req.robot_id, req.boot_id, tick)
        if key[2] <= self.last_tick:
            self._reject(
                query,
                "stale",
                f"request of robot {key[0]} stamped tick {key[2]}, but tick {self.last_tick} is already over",
            )
            return
        if len(self.pending) >= self.max_pending:
            self._reject(query, "overloaded", f"{len(self.pending)} requests already waiting")
            return
        old = self.pending.pop(key, None)
        if old is not None:  # one request per robot, boot and tick: the newer replaces it
            self._reject(old[0], "superseded", f"request {key} superseded")
        self.pending[key] = (query, req, time.perf_counter())

    def _on_uploads_paced(self, queries: list[zenoh.Query]) -> None:
        """Paced: answer each request as it comes, with the world's truth of that moment.
        One truth query names every robot at hand, so a burst (every robot at time 0)
        costs one round trip to the world, not one per request."""
        asked = []
        for query in queries:
            got = self._request(query)
            if got is not None:
                asked.append((query, *got))
        if not asked:
            return
        truth = self._in_nest(sorted({req.robot_id for _, req, _ in asked}))
        valid = []
        for query, req, tick in asked:
            in_nest, boot = truth.get(req.robot_id, (False, -1))
            if boot >= 0 and req.boot_id != boot:  # boot ids are public: check, not trust
                self._reject(query, "wrong-boot", f"robot {req.robot_id} runs boot {boot}, not {req.boot_id}")
            else:
                valid.append((query, req, in_nest, tick))
        self._answer_all(valid)

    def _in_nest(self, robot_ids: list[int]) -> dict[int, tuple[bool, int]]:
        """Whether each robot stands in the nest, alive, by the world's ground truth, and
        the boot id of its live process; a robot it gave no truth for is not in the nest
        (refuse rather than trust the robot)."""
        payload = codec.encode("truth_query", {"robot_ids": robot_ids})
        for reply in self.session.get(self.keys.truth, payload=payload, timeout=TRUTH_TIMEOUT_S):
            if reply.ok is not None:
                try:
                    truth = codec.decode("truth", reply.ok.payload.to_bytes())
                except codec.ProtocolError:
                    self.core.counters["rejected.truth"] += 1
                    continue
                return {rid: (in_nest and alive, boot) for rid, _, _, in_nest, alive, boot in truth["robots"]}
        return {}

    def _answer_all(self, asked: list[tuple[zenoh.Query, ServerRequest, bool, int]]) -> None:
        """Handle (query, request, in the nest, tick) in order, in one commit, then reply."""
        dt = self.core.scenario.params.world.tick_s
        replies = self.core.handle_all([(req, in_nest, tick * dt) for _, req, in_nest, tick in asked])
        for (query, req, _, tick), reply in zip(asked, replies):
            delay = self.links.decide("assignments", req.robot_id)
            if delay is LOST:  # emulated loss: the robot treats this as no answer at all
                query.reply_err(b"link-loss: the reply was lost on the way (fault injection)")
                continue
            query.reply(query.key_expr, codec.encode("reply", reply, deliver_tick=reply_due_tick(tick, delay)))

    def _on_tick(self, query: zenoh.Query) -> None:
        try:
            fields = codec.decode("tick_end", _payload(query))
        except codec.ProtocolError as exc:
            self._reject(query, exc.reason, f"tick_end: {exc}")
            return
        tick = fields["tick"]
        wanted = {(rid, boot, tick): in_nest for rid, in_nest, boot in fields["requests"]}
        deadline = time.perf_counter() + REQUEST_WAIT_S
        while not wanted.keys() <= self.pending.keys() and time.perf_counter() < deadline:
            try:  # the robots' requests may still be on their way
                self._dispatch(self.inbox.get(timeout=max(0.0, deadline - time.perf_counter())))
            except queue.Empty:
                break
        asked = []
        for key in in_robot_order(wanted):  # (robot, boot, tick) keys
            item = self.pending.pop(key, None)
            if item is None:
                self.core.counters["missing"] += 1
                continue
            asked.append((item[0], item[1], wanted[key], tick))
        self._answer_all(asked)
        handled = len(asked)
        self.last_tick = tick
        boots = {rid: boot for rid, _, boot in fields["requests"]}
        for key in [k for k in self.pending if k[2] == tick and boots.get(k[0], k[1]) != k[1]]:
            self._reject(
                self.pending.pop(key)[0], "wrong-boot", f"robot {key[0]} runs boot {boots[key[0]]}, not {key[1]}"
            )
        self._expire(lambda key, since: key[2] <= tick)
        query.reply(query.key_expr, codec.encode("tick_done", {"tick": tick, "handled": handled}))
        self._publish_grid()

    def _expire(self, old) -> None:
        """Refuse the waiting requests the world never announced."""
        for key in [k for k, v in self.pending.items() if old(k, v[2])]:
            q = self.pending.pop(key)[0]
            self._reject(
                q, "unannounced", f"robot {key[0]} boot {key[1]}: the world reported no such request at tick {key[2]}"
            )

    def _publish_grid(self, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self.last_grid < GRID_PERIOD_S:
            return
        self.last_grid = now
        g = self.core.grid
        ph = self.core.pheromones
        self.grid_pub.put(
            codec.encode(
                "grid",
                {
                    "n": g.n,
                    "cell_m": g.cell_m,
                    "visits": g.visits.ravel().tolist(),
                    "reservations": g.reservations.ravel().tolist(),
                    "waypoints": [[w.x, w.y, w.laid_s] for w in ph.waypoints],
                    "counters": self.counters,
                },
            )
        )

    def _dispatch_all(self, first: tuple[str, Any]) -> None:
        """``first`` and, paced, whatever else is queued now, the uploads as one batch.
        (Lockstep, one at a time: a tick's handling takes its requests from the inbox.)"""
        items = [first]
        while self.clock == Clock.PACED and len(items) < self.max_pending:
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
            self._on_upload(obj)
        elif kind == "uploads":
            self._on_uploads_paced(obj)
        elif kind == "tick":
            self._on_tick(obj)
        elif kind == "world":  # the world may vanish briefly: give it a grace period
            self.world_gone_since = (
                (self.world_gone_since or time.monotonic()) if obj == zenoh.SampleKind.DELETE else None
            )

    def serve(self) -> None:
        """Serve until the world has gone away for good."""
        settle_heap()
        while self.world_gone_since is None or time.monotonic() - self.world_gone_since < WORLD_GRACE_S:
            try:
                self._dispatch_all(self.inbox.get(timeout=0.5))
            except queue.Empty:
                pass
            now = time.perf_counter()
            self._expire(lambda key, since, now=now: now - since > PENDING_MAX_AGE_S)
            self._publish_grid()
        self._publish_grid(force=True)


def _payload(query: zenoh.Query) -> bytes:
    """A query's payload; a query without one reads as empty (and fails validation)."""
    return query.payload.to_bytes() if query.payload is not None else b""
