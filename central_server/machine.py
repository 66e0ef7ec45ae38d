"""The server node's rules as a state machine: decoded requests in, replies out.

It checks every request (its schema, that it came on its own robot's key, its
boot against the world's), keeps lockstep requests until the world's end of
their tick, batches paced ones around one ground-truth answer, and turns the
core's replies into ``Reply``/``ReplyError`` actions addressed to the query
handles the shell gave it. It never touches the network or the clock: the shell
(``central_server.node``) asks the world for truth, passes in ``now`` and
carries the actions out.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from central_server.server import CentralServer
from central_server.store import Store
from protocol import codec
from protocol.actions import Action, Publish, Reply, ReplyError
from protocol.exchange import in_robot_order, reply_due_tick
from protocol.keys import Keys
from protocol.links import LOST, LinkLayer
from protocol.messages import NestTruth, ServerRequest
from protocol.rejections import Rejections
from protocol.scenario import Scenario
from protocol.seeds import SERVER, streams
from protocol.timing import PENDING_MAX_AGE_S, WORLD_GRACE_S

log = logging.getLogger("server")
LINK_LOSS = "link-loss: the reply was lost on the way (fault injection)"

RequestKey = tuple[int, int, int]  # (robot, boot, tick)
# one truth query's share of a burst: its cells' answers (up to 9 bytes a tick) stay
# well inside the truth message's cap
CELLS_A_QUERY = 8192
ROBOTS_A_QUERY = 1024


@dataclass(frozen=True)
class Upload:
    """A robot's request: the query handle to answer, its key and payload."""

    query: Any
    key: str
    payload: bytes


@dataclass(frozen=True)
class Asked:
    """A checked request, waiting for its answer."""

    query: Any
    request: ServerRequest
    tick: int


class ServerMachine:
    def __init__(self, core: CentralServer, keys: Keys, scenario: Scenario, world_grace_s: float = WORLD_GRACE_S):
        self.core = core
        self.keys = keys
        self.dt = scenario.params.world.tick_s
        self.links = LinkLayer(scenario.params.faults, scenario.seed, scenario.robots, self.dt, ("assignments",))
        self.rejections = Rejections(log)
        # lockstep: requests waiting for the world's end of tick, by (robot, boot, tick)
        self.pending: dict[RequestKey, tuple[Asked, float]] = {}
        self.max_pending = 4 * scenario.robots + 16  # bounded, whatever a hostile client sends
        self.last_tick = -1
        self.world_gone_since: float | None = None
        self.world_grace_s = world_grace_s
        self._asked: dict[int, list[int]] = {}  # robot -> the cells the last truth query asked

    @property
    def counters(self) -> dict[str, int]:
        return {**self.core.counters, **self.links.counters}

    def reject(self, query: Any, reason: str, text: str) -> ReplyError:
        self.core.counters["rejected"] += 1
        self.core.counters[f"rejected.{reason}"] += 1
        if not text.startswith(reason):
            text = f"{reason}: {text}"
        self.rejections.note(reason, text)
        return ReplyError(query, text)

    def check(self, upload: Upload) -> Asked | ReplyError:
        """The request an upload carries, or the clear error it gets. A request must come
        on its own robot's key (the router lets robot r query only server/upload/r, so
        the key says who sent it)."""
        try:
            fields = codec.decode("request", upload.payload)
            if self.keys.uploader_of(upload.key) != fields["robot_id"]:
                raise codec.ProtocolError("impostor", f"a request of robot {fields['robot_id']} on {upload.key}")
        except codec.ProtocolError as exc:
            return self.reject(upload.query, exc.reason, str(exc))
        except ValueError:
            return self.reject(upload.query, "impostor", f"no robot id in {upload.key}")
        return Asked(upload.query, codec.as_message(ServerRequest, fields), fields["tick"])

    def answer(self, asked: list[tuple[Asked, NestTruth]]) -> list[Action]:
        """Handle (request, its robot's truth) in order, in one commit, then reply to each."""
        replies = self.core.handle_all([(a.request, truth, a.tick * self.dt) for a, truth in asked])
        out: list[Action] = []
        for (a, _), reply in zip(asked, replies):
            delay = self.links.decide("assignments", a.request.robot_id)
            if delay is LOST:  # emulated loss: the robot treats this as no answer at all
                out.append(ReplyError(a.query, LINK_LOSS))
            else:
                out.append(Reply(a.query, codec.encode("reply", reply, deliver_tick=reply_due_tick(a.tick, delay))))
        return out

    def truth_queries(self, asked: list[Asked]) -> list[bytes]:
        """The ground-truth queries naming every robot at hand and the cells its requests'
        positions lie in: a burst costs one round trip, or a few where its cells would
        not fit one message. A robot's cells are capped (its repeats are refused anyway),
        so one robot's hostile requests cannot make the others' queries too large."""
        cells: dict[int, set[int]] = {}
        for a in asked:
            mine = cells.setdefault(a.request.robot_id, set())
            mine.update(self.core.cells_to_check(a.request))
            if len(mine) > codec.MAX_CELLS_ASKED:
                cells[a.request.robot_id] = set(sorted(mine)[: codec.MAX_CELLS_ASKED])
        self._asked = {rid: sorted(c) for rid, c in sorted(cells.items()) if c}  # for ``truth``
        queries, robots, rows, load = [], [], [], 0
        for rid in sorted(cells):
            if robots and (load + len(cells[rid]) > CELLS_A_QUERY or len(robots) == ROBOTS_A_QUERY):
                queries.append(codec.encode("truth_query", {"robot_ids": robots, "cells": rows}))
                robots, rows, load = [], [], 0
            robots.append(rid)
            if rid in self._asked:
                rows.append([rid, self._asked[rid]])
                load += len(self._asked[rid])
        queries.append(codec.encode("truth_query", {"robot_ids": robots, "cells": rows}))
        return queries

    # -- lockstep ---------------------------------------------------------------------
    def keep(self, upload: Upload, now: float) -> list[Action]:
        """Lockstep: keep the request until the world's end of its tick."""
        asked = self.check(upload)
        if isinstance(asked, ReplyError):
            return [asked]
        req = asked.request
        key = (req.robot_id, req.boot_id, asked.tick)
        if asked.tick <= self.last_tick:
            return [
                self.reject(
                    asked.query,
                    "stale",
                    f"request of robot {key[0]} stamped tick {key[2]}, but tick {self.last_tick} is already over",
                )
            ]
        if len(self.pending) >= self.max_pending:
            return [self.reject(asked.query, "overloaded", f"{len(self.pending)} requests already waiting")]
        out: list[Action] = []
        old = self.pending.pop(key, None)
        if old is not None:  # one request per robot, boot and tick: the newer replaces it
            out.append(self.reject(old[0].query, "superseded", f"request {key} superseded"))
        self.pending[key] = (asked, now)
        return out

    def tick_end(self, query: Any, payload: bytes) -> dict | ReplyError:
        """The world's end of tick, checked; its fields or the error it gets."""
        try:
            return codec.decode("tick_end", payload)
        except codec.ProtocolError as exc:
            return self.reject(query, exc.reason, f"tick_end: {exc}")

    @staticmethod
    def wanted(tick_end: dict) -> dict[RequestKey, tuple[bool, int]]:
        """The requests the world announced for its tick: (robot, boot, tick) -> (may
        upload, nest visit)."""
        tick = tick_end["tick"]
        return {(rid, boot, tick): (in_nest, visit) for rid, in_nest, boot, visit in tick_end["requests"]}

    def has_all(self, tick_end: dict) -> bool:
        return self.wanted(tick_end).keys() <= self.pending.keys()

    def cells_queries(self, tick_end: dict) -> list[bytes]:
        """The truth queries for the cells the tick's announced requests name (none: they
        name no position, and the tick end says all else)."""
        asked = [self.pending[k][0] for k in self.wanted(tick_end) if k in self.pending]
        if not any(self.core.cells_to_check(a.request) for a in asked):
            return []
        return self.truth_queries(asked)

    def finish_tick(
        self, query: Any, tick_end: dict, passed: dict[int, tuple[NestTruth, int]] | None = None
    ) -> list[Action]:
        """Handle the tick's announced requests in robot-id order with the world's truth
        (the tick end's, and ``passed``: ``truth`` of the answers to ``cells_queries``), refuse
        the rest of that tick, and tell the world the tick is done."""
        tick, wanted = tick_end["tick"], self.wanted(tick_end)
        asked = []
        for key in in_robot_order(wanted):  # (robot, boot, tick) keys
            item = self.pending.pop(key, None)
            if item is None:
                self.core.counters["missing"] += 1
                continue
            in_nest, visit = wanted[key]
            cells = passed[key[0]][0].passed if passed and key[0] in passed else {}
            asked.append((item[0], NestTruth(in_nest, visit, tick, cells)))
        out = self.answer(asked)
        self.last_tick = tick
        boots = {rid: boot for rid, _, boot, _ in tick_end["requests"]}
        for key in [k for k in self.pending if k[2] == tick and boots.get(k[0], k[1]) != k[1]]:
            out.append(self._wrong_boot(self.pending.pop(key)[0]))
        out += self._expire(lambda key, since: key[2] <= tick)
        out.append(Reply(query, codec.encode("tick_done", {"tick": tick, "handled": len(asked)})))
        return out

    def _wrong_boot(self, asked: Asked) -> ReplyError:
        """Boot ids are checked, not trusted: the refusal does not say which boot is live."""
        r = asked.request
        return self.reject(asked.query, "wrong-boot", f"boot {r.boot_id} is not robot {r.robot_id}'s live process")

    def expire(self, now: float) -> list[Action]:
        """Refuse the waiting requests older than any tick end could be."""
        return self._expire(lambda key, since: now - since > PENDING_MAX_AGE_S)

    def _expire(self, old) -> list[Action]:
        """Refuse the waiting requests the world never announced."""
        return [
            self.reject(
                self.pending.pop(key)[0].query,
                "unannounced",
                f"robot {key[0]} boot {key[1]}: the world reported no such request at tick {key[2]}",
            )
            for key in [k for k, v in self.pending.items() if old(k, v[1])]
        ]

    # -- paced --------------------------------------------------------------------------
    def check_all(self, uploads: list[Upload]) -> tuple[list[Asked], list[Action]]:
        """Paced: the checked requests at hand and the errors of the others."""
        asked, errors = [], []
        for upload in uploads:
            got = self.check(upload)
            (errors if isinstance(got, ReplyError) else asked).append(got)
        return asked, errors

    def truth(self, payload: bytes | None) -> dict[int, tuple[NestTruth, int]]:
        """Each robot's truth from the world's answer, with its bound boot: whether it
        stands in the nest, alive, its nest visit and when it last stood in the cells
        asked; a robot it gave no truth for is not in the nest (refuse rather than trust
        the robot). ``None``: no valid answer came."""
        if payload is None:
            return {}
        try:
            truth = codec.decode("truth", payload)
        except codec.ProtocolError:
            self.core.counters["rejected.truth"] += 1
            raise
        tick = truth["tick"]
        return {
            rid: (NestTruth(in_nest and alive, visit, tick, dict(zip(self._asked.get(rid, ()), passed))), boot)
            for rid, _, _, in_nest, alive, boot, visit, passed in truth["robots"]
        }

    def answer_paced(self, asked: list[Asked], truth: dict[int, tuple[NestTruth, int]]) -> list[Action]:
        """Paced: answer each request with the world's truth of that moment."""
        out: list[Action] = []
        valid = []
        for a in asked:
            facts, boot = truth.get(a.request.robot_id, (NestTruth(False, 0, 0), -1))
            if boot >= 0 and a.request.boot_id != boot:
                out.append(self._wrong_boot(a))
            else:
                valid.append((a, facts))
        return out + self.answer(valid)

    # -- the world and observers --------------------------------------------------------
    def world_seen(self, present: bool, now: float) -> None:
        """The world may vanish briefly: it is gone once away for the grace period."""
        self.world_gone_since = None if present else (self.world_gone_since or now)

    def world_gone(self, now: float) -> bool:
        return self.world_gone_since is not None and now - self.world_gone_since >= self.world_grace_s

    def grid(self) -> Publish:
        return Publish(self.keys.grid, codec.encode("grid", {**self.core.observed(), "counters": self.counters}))


def server_machine(scenario: Scenario, keys: Keys, store: Store, world_grace_s: float = WORLD_GRACE_S) -> ServerMachine:
    """A server process's machine, its core restored from ``store`` (a server that
    restarts after an outage goes on from what it had stored)."""
    core = CentralServer(scenario, streams(scenario)[SERVER], store)
    restarted = core.served or core.grid.counts.any()
    if restarted and not core.rng_restored:
        # a store that does not say how far the stream had got: a fresh one, not a replay
        core.rng = np.random.default_rng([scenario.seed, int(time.time_ns() % 2**32)])
    machine = ServerMachine(core, keys, scenario, world_grace_s)
    if restarted:  # its assignments' link decisions: a new process's, as in process
        for rid in range(scenario.robots):
            machine.links.restart("assignments", rid, 1)
    return machine
