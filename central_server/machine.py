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
from dataclasses import dataclass
from typing import Any

from central_server.server import CentralServer
from protocol import codec
from protocol.actions import Action, Publish, Reply, ReplyError
from protocol.exchange import in_robot_order, reply_due_tick
from protocol.keys import Keys
from protocol.links import LOST, LinkLayer
from protocol.messages import ServerRequest
from protocol.rejections import Rejections
from protocol.scenario import Scenario
from protocol.timing import PENDING_MAX_AGE_S, WORLD_GRACE_S

log = logging.getLogger("server")
LINK_LOSS = "link-loss: the reply was lost on the way (fault injection)"

RequestKey = tuple[int, int, int]  # (robot, boot, tick)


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

    def answer(self, asked: list[tuple[Asked, bool]]) -> list[Action]:
        """Handle (request, in the nest) in order, in one commit, then reply to each."""
        replies = self.core.handle_all([(a.request, in_nest, a.tick * self.dt) for a, in_nest in asked])
        out: list[Action] = []
        for (a, _), reply in zip(asked, replies):
            delay = self.links.decide("assignments", a.request.robot_id)
            if delay is LOST:  # emulated loss: the robot treats this as no answer at all
                out.append(ReplyError(a.query, LINK_LOSS))
            else:
                out.append(Reply(a.query, codec.encode("reply", reply, deliver_tick=reply_due_tick(a.tick, delay))))
        return out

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
    def wanted(tick_end: dict) -> dict[RequestKey, bool]:
        """The requests the world announced for its tick: (robot, boot, tick) -> may upload."""
        tick = tick_end["tick"]
        return {(rid, boot, tick): in_nest for rid, in_nest, boot in tick_end["requests"]}

    def has_all(self, tick_end: dict) -> bool:
        return self.wanted(tick_end).keys() <= self.pending.keys()

    def finish_tick(self, query: Any, tick_end: dict) -> list[Action]:
        """Handle the tick's announced requests in robot-id order with the world's truth,
        refuse the rest of that tick, and tell the world the tick is done."""
        tick, wanted = tick_end["tick"], self.wanted(tick_end)
        asked = []
        for key in in_robot_order(wanted):  # (robot, boot, tick) keys
            item = self.pending.pop(key, None)
            if item is None:
                self.core.counters["missing"] += 1
                continue
            asked.append((item[0], wanted[key]))
        out = self.answer(asked)
        self.last_tick = tick
        boots = {rid: boot for rid, _, boot in tick_end["requests"]}
        for key in [k for k in self.pending if k[2] == tick and boots.get(k[0], k[1]) != k[1]]:
            text = f"robot {key[0]} runs boot {boots[key[0]]}, not {key[1]}"
            out.append(self.reject(self.pending.pop(key)[0].query, "wrong-boot", text))
        out += self._expire(lambda key, since: key[2] <= tick)
        out.append(Reply(query, codec.encode("tick_done", {"tick": tick, "handled": len(asked)})))
        return out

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

    @staticmethod
    def truth_query(asked: list[Asked]) -> bytes:
        """One ground-truth query naming every robot at hand: a burst costs one round trip."""
        return codec.encode("truth_query", {"robot_ids": sorted({a.request.robot_id for a in asked})})

    def truth(self, payload: bytes | None) -> dict[int, tuple[bool, int]]:
        """Whether each robot stands in the nest, alive, and its bound boot, from the
        world's answer; a robot it gave no truth for is not in the nest (refuse rather
        than trust the robot). ``None``: no valid answer came."""
        if payload is None:
            return {}
        try:
            truth = codec.decode("truth", payload)
        except codec.ProtocolError:
            self.core.counters["rejected.truth"] += 1
            raise
        return {rid: (in_nest and alive, boot) for rid, _, _, in_nest, alive, boot in truth["robots"]}

    def answer_paced(self, asked: list[Asked], truth: dict[int, tuple[bool, int]]) -> list[Action]:
        """Paced: answer each request with the world's truth of that moment."""
        out: list[Action] = []
        valid = []
        for a in asked:
            in_nest, boot = truth.get(a.request.robot_id, (False, -1))
            if boot >= 0 and a.request.boot_id != boot:  # boot ids are public: check, not trust
                text = f"robot {a.request.robot_id} runs boot {boot}, not {a.request.boot_id}"
                out.append(self.reject(a.query, "wrong-boot", text))
            else:
                valid.append((a, in_nest))
        return out + self.answer(valid)

    # -- the world and observers --------------------------------------------------------
    def world_seen(self, present: bool, now: float) -> None:
        """The world may vanish briefly: it is gone once away for the grace period."""
        self.world_gone_since = None if present else (self.world_gone_since or now)

    def world_gone(self, now: float) -> bool:
        return self.world_gone_since is not None and now - self.world_gone_since >= self.world_grace_s

    def grid(self) -> Publish:
        g, ph = self.core.grid, self.core.pheromones
        return Publish(
            self.keys.grid,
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
            ),
        )
