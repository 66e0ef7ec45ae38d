"""The robot node: one brain in its own OS process, carried over Zenoh.

It hears only its own wake key from the world, answers on its cmd key, and
talks to the server only for a request the brain made in the nest. A request
is sent when the brain makes it; its reply is attached to the brain's next
wake (in lockstep that is the next tick, as in the in-process engine). No
reply within the timeout means ``server_lost``: the brain falls back to the
uninformed search and keeps its frozen batch.

Paced, a wake is answered on the Zenoh thread that received it: no hand-over
to the main thread, which only watches the world's liveliness. Lockstep may
wait for a reply at a wake, which must not block the thread that receives it,
so there the main thread answers.

Paced, the server's reply is itself the event that wakes the brain (DESIGN.md
lists it among the wake events): it happens in this process, so the brain is
woken here, on the thread the reply came in on, with its last observation at
the reply's due tick, and the answer goes to the world marked ``self_woken``.
Meanwhile the world is not asked to wake the brain every tick to find the
reply still out (the brain asks for a wake only after twice the timeout, a
safety net). Lockstep keeps the in-process engine's order: the reply comes
with the next wake.
"""

from __future__ import annotations

import logging
import queue
import secrets
import threading
import time

import zenoh

from protocol import codec
from protocol.exchange import arrival_tick, lost_reply_tick
from protocol.keys import Keys
from protocol.links import LOST, LinkLayer
from protocol.messages import Observation, ServerReply
from protocol.rejections import Rejections
from protocol.scenario import Scenario
from protocol.seeds import robot_rng
from protocol.session import counting_memory_errors, direct
from protocol.timing import ROBOT_STARTUP_S, SERVER_TIMEOUT_S, WORLD_GRACE_S, Clock
from robot_agent.registry import make_brain

log = logging.getLogger("robot")
WORLD_GONE = object()
WORLD_BACK = object()
NOTHING_SENT = object()  # the link layer lost the request: no answer will come
FAILED = object()  # answering a wake raised on the Zenoh thread: the main thread re-raises
TIMEOUT = "Timeout"  # zenoh's error reply when a query's timeout ran out: no answer


class RobotNode:
    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        scenario: Scenario,
        robot_id: int,
        restarts: int = 0,
        server_timeout_s: float = SERVER_TIMEOUT_S,
        startup_s: float = ROBOT_STARTUP_S,
        clock: Clock = Clock.LOCKSTEP,
    ):
        self.session = session
        # lockstep: a due reply is waited for (the server answered at the tick's end, so it
        # is on its way); paced: a robot never stalls its wake on the server, and a reply
        # not in yet is attached to a later wake (the brain holds in the nest meanwhile)
        self.wait_for_replies = clock == Clock.LOCKSTEP
        self.keys = keys
        self.robot_id = robot_id
        self.boot_id = secrets.randbits(31)  # new at every process start
        self.brain = make_brain(
            scenario, robot_id, robot_rng(scenario.seed, scenario.robots, robot_id, restarts), self.boot_id
        )
        self.server_timeout_s = server_timeout_s
        self.links = LinkLayer(
            scenario.params.faults, scenario.seed, scenario.robots, scenario.params.world.tick_s, ("uploads",)
        )
        self.stash: tuple[int, ServerReply | None] | None = None  # a reply not due yet
        self.inbox: queue.Queue = queue.Queue()
        self.pending = None  # the reply handler of an outstanding server request
        self.pending_trip = 0
        self.request_tick = 0  # the tick the outstanding request reaches the server
        self.counters = {
            "wakes": 0,
            "dropped_wakes": 0,
            "rejected": 0,
            "requests": 0,
            "server_lost": 0,
            "acked_batches": 0,
            "acked_visits": 0,
            "reply_wakes": 0,
            "memory_errors": 0,
        }
        self.rejections = Rejections(log)
        self.fault_alloc_mib = 0
        self.hog = None
        self.failure: BaseException | None = None
        # one wake at a time, whichever thread delivers it; re-entrant, because a get's
        # end (its drop callback) may run inside ``get`` itself when no server is there
        self.lock = threading.RLock()
        self.answering = False
        self.reply_woke = False  # a reply came in while a wake was being answered
        self.last_wake: dict | None = None  # the newest wake's fields, for a reply's wake
        self.closed = False
        # paced, while a reply is out the world wakes the brain only after this long
        self.reply_wait_ticks = 2 * round(server_timeout_s / scenario.params.world.tick_s) + 1
        s = session
        self.pub = s.declare_publisher(keys.cmd(robot_id), express=True)  # as the wakes
        self.world_sub = s.liveliness().declare_subscriber(keys.alive_world, self._world_liveliness, history=True)
        self.querier = s.declare_querier(keys.upload(robot_id), timeout=server_timeout_s)
        self._wait_for_server(startup_s)
        # once all it answers with exists (paced, a wake is answered as it arrives)
        self.sub = s.declare_subscriber(
            keys.wake(robot_id),
            direct(
                counting_memory_errors(
                    self.counters,
                    (lambda sm: self.inbox.put(sm.payload.to_bytes())) if self.wait_for_replies else self._on_wake,
                )
            ),
        )
        # declared last: the world starts the run once every robot is alive, so by then
        # every robot can reach the server's queryable
        self.token = s.liveliness().declare_token(keys.alive_robot(robot_id, self.boot_id))

    def _wait_for_server(self, timeout_s: float) -> None:
        """A get with no matching queryable returns at once, empty: wait until routes exist."""
        deadline = time.monotonic() + timeout_s
        while not self.querier.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.02)

    def _world_liveliness(self, sample) -> None:
        self.inbox.put(WORLD_GONE if sample.kind == zenoh.SampleKind.DELETE else WORLD_BACK)

    def close(self) -> None:
        with self.lock:
            self.closed = True  # a query that ends with the session wakes nothing
        for ent in (self.token, self.sub, self.world_sub, self.querier, self.pub):
            try:
                ent.undeclare()
            except Exception:
                pass

    def _valid_wake(self, payload: bytes) -> dict | None:
        """A wake's checked fields; None for a malformed one (counted)."""
        try:
            fields = codec.decode("wake", payload)
            if fields["robot_id"] != self.robot_id:
                raise codec.ProtocolError("impostor", f"wake for robot {fields['robot_id']}")
        except codec.ProtocolError as exc:
            self.counters["rejected"] += 1
            self.rejections.note(exc.reason, f"wake: {exc}")
            return None
        return fields

    def _next_wake(self) -> dict | object:
        """The newest valid wake's fields (older ones are stale; every malformed one is
        counted), or WORLD_GONE once the world has been away longer than the grace period.
        Paced, wakes are answered as they come and this returns only WORLD_GONE."""
        newest, gone_since = None, None
        while True:
            timeout = None if gone_since is None else max(0.0, gone_since + WORLD_GRACE_S - time.monotonic())
            try:
                got = self.inbox.get(timeout=timeout) if newest is None else self.inbox.get_nowait()
            except queue.Empty:
                return newest if newest is not None else WORLD_GONE  # (the grace ran out)
            if got is FAILED:
                raise self.failure
            if got is WORLD_GONE:
                gone_since = gone_since or time.monotonic()
                continue
            if got is WORLD_BACK:
                gone_since = None
                continue
            fields = self._valid_wake(got)
            if fields is None:
                continue
            if newest is not None:
                self.counters["dropped_wakes"] += 1
            newest = fields

    def _on_wake(self, sample) -> None:
        """Paced: answer a wake on the Zenoh thread that received it."""
        self._guarded(self._answer_valid, sample.payload.to_bytes())

    def _answer_valid(self, payload: bytes) -> None:
        fields = self._valid_wake(payload)
        if fields is not None:
            self._answer(fields)

    def _guarded(self, fn, *args) -> None:
        """Run ``fn`` under the lock on a Zenoh thread; what it raises ends the process."""
        with self.lock:
            if self.failure is not None or self.closed:
                return
            try:
                fn(*args)
            except BaseException as exc:  # a memory cap hit, say: the process must end
                self.failure = exc
                self.inbox.put(FAILED)

    # -- paced: the server's reply wakes the brain ---------------------------------------
    def _request(self, request: bytes) -> None:
        """Paced: send a request whose reply (or its absence) wakes the brain here."""
        token = object()
        self.pending = token  # before ``get``: its end may be called inside it
        self.querier.get(
            direct(
                lambda reply: self._guarded(self._took, token, reply), lambda: self._guarded(self._took, token, None)
            ),
            payload=request,
        )

    def _took(self, token, reply) -> None:
        """A reply (None: the query ended) to request ``token``; the first valid one, or
        the end without one (no answer), wakes the brain."""
        if self.pending is not token:
            return  # answered already: this is the query's end, or a second reply
        got = (lost_reply_tick(self.request_tick), None) if reply is None else self._interpret(reply)
        if got is None:
            return  # malformed (counted): wait for another reply or the end
        self.pending, self.stash = None, got
        self.reply_woke = True
        if not self.answering:  # else the wake being answered takes it up when done
            self._answer(None)

    def _server_answer(self, obs: Observation, now_tick: int) -> Observation:
        """Attach the server's reply (or its absence) once it is due at this wake."""
        # (paced, a sent request's reply is taken by ``_took``, not looked for here)
        sent = self.wait_for_replies and self.pending is not None and self.pending is not NOTHING_SENT
        if self.pending is NOTHING_SENT or (sent and now_tick > self.request_tick):
            if not sent:  # a lost message's absence is noticed when its reply would be due
                got = (lost_reply_tick(self.request_tick), None)
            else:
                got = self._receive(self.pending)
            if got is not None:
                self.pending, self.stash = None, got
        if self.stash is None or self.stash[0] > obs.tick:
            return obs
        reply, self.stash = self.stash[1], None
        if reply is None:
            self.counters["server_lost"] += 1
            return obs._replace(server_lost=True)
        return obs._replace(reply=reply)

    def _receive(self, handler) -> tuple[int, ServerReply | None]:
        """(the tick the reply is due, the reply); None for no reply or an emulated loss.
        Waits for the first valid reply or the query's timeout."""
        for reply in handler:
            got = self._interpret(reply)
            if got is not None:
                return got
        return 0, None

    def _interpret(self, reply) -> tuple[int, ServerReply | None] | None:
        """A reply as (due tick, reply or None); None for a malformed one (counted)."""
        if reply.ok is not None:
            try:
                fields = codec.decode("reply", reply.ok.payload.to_bytes())
            except codec.ProtocolError as exc:
                self.counters["rejected"] += 1
                self.rejections.note(exc.reason, f"reply: {exc}")
                return None
            return fields["deliver_tick"], codec.as_message(ServerReply, fields)
        text = reply.err.payload.to_bytes().decode(errors="replace")
        if text.startswith("link-loss") or text == TIMEOUT:
            return lost_reply_tick(self.request_tick), None
        return 0, ServerReply(self.robot_id, self.pending_trip, False, error=text[:200])

    def report(self) -> dict:
        pending = getattr(self.brain, "pending", None)
        return {
            "robot_id": self.robot_id,
            "boot_id": self.boot_id,
            **self.counters,
            **self.links.counters,
            "pending_visits": len(pending[1]) if pending else 0,
        }

    def run(self, fault_alloc_mib: int = 0) -> None:
        """Answer wakes until the world is gone for good."""
        self.fault_alloc_mib = fault_alloc_mib
        while True:
            fields = self._next_wake()
            if fields is WORLD_GONE:
                return
            with self.lock:
                self._answer(fields)

    def _answer(self, fields: dict | None) -> None:
        """Answer a wake (None: none), then the wake by a reply that came in meanwhile."""
        self.answering = True
        try:
            if fields is not None:
                self.counters["wakes"] += 1
                self._answer_one(fields, self_woken=False)
            while self.reply_woke:
                self.reply_woke = False
                self.counters["reply_wakes"] += 1
                tick = max(self.last_wake["tick"], self.stash[0])
                # the last observation at the reply's due tick, its one-off events taken
                self._answer_one(
                    {
                        **self.last_wake,
                        "tick": tick,
                        "sent_tick": tick,
                        "arrived": False,
                        "picked_up": False,
                        "density": 0,
                        "delivered": False,
                    },
                    self_woken=True,
                )
        finally:
            self.answering = False

    def _answer_one(self, fields: dict, self_woken: bool) -> None:
        self.last_wake = fields
        obs = codec.as_message(Observation, fields)
        if self.fault_alloc_mib and self.hog is None:  # fault injection: a brain that bloats
            self.hog = bytearray(self.fault_alloc_mib * 1024 * 1024)
        obs = self._server_answer(obs, fields["sent_tick"])
        batch = getattr(self.brain, "pending", None)
        cmd = self.brain.step(obs)
        if batch is not None and getattr(self.brain, "pending", None) is None:
            self.counters["acked_batches"] += 1  # the server stored it: counted here once
            self.counters["acked_visits"] += len(batch[1])
        request_tick, request = -1, None
        if cmd.request is not None:
            self.counters["requests"] += 1
            self.pending_trip = cmd.request.trip
            delay = self.links.decide("uploads", self.robot_id)
            if delay is LOST:  # emulated loss: nothing is sent, no answer will come
                self.pending = NOTHING_SENT
                self.request_tick = fields["sent_tick"]
            else:
                # when it reaches the server: the world's tick now (a late wake's own tick
                # is older), plus the link's delay; the in-process engine does the same
                request_tick = arrival_tick(fields["sent_tick"], delay)
                self.request_tick = request_tick
                request = codec.encode("request", cmd.request, tick=request_tick)
        # lockstep: the request first, so it is at the server when the tick ends; paced:
        # the answer first, the world is waiting for it and the server is not
        if request is not None and self.wait_for_replies:
            self.pending = self.querier.get(payload=request)
        elif not self.wait_for_replies and (request is not None or self._reply_out()):
            # the reply wakes the brain: the world need not look in every tick meanwhile
            cmd = cmd._replace(wake_tick=max(cmd.wake_tick, obs.tick + self.reply_wait_ticks))
        queue_ = getattr(self.brain, "queue", ())
        self.pub.put(
            codec.encode(
                "cmd",
                cmd,
                robot_id=self.robot_id,
                boot_id=self.boot_id,
                tick=obs.tick,
                request_tick=request_tick,
                trips=getattr(self.brain, "trip", 0),
                queue_fill=len(queue_),
                self_woken=self_woken,
            )
        )
        if request is not None and not self.wait_for_replies:
            self._request(request)  # last: its end may wake the brain inside this call

    def _reply_out(self) -> bool:
        return self.pending is not None and self.pending is not NOTHING_SENT
