"""The robot node: one brain in its own OS process, its state machine
(``robot_agent.machine``) carried over Zenoh.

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

Paced, the server's reply is itself the event that wakes the brain (docs/architecture.md
lists the wake events): it happens in this process, so the brain is
woken here, on the thread the reply came in on, with its last observation at
the reply's due tick, and the answer goes to the world marked ``self_woken``.
Meanwhile the world is not asked to wake the brain every tick to find the
reply still out (the brain asks for a wake only after twice the timeout, a
safety net). Lockstep keeps the in-process engine's order: the reply comes
with the next wake. The machine decides what to send; this shell owns the
threads, the lock and the session.
"""

from __future__ import annotations

import logging
import queue
import secrets
import threading
import time

import zenoh

from protocol.actions import Action, Publish
from protocol.keys import Keys
from protocol.process import wake_main_on_sigterm
from protocol.scenario import Scenario
from protocol.session import congestion, counting_memory_errors, direct, undeclare
from protocol.timing import ROBOT_STARTUP_S, ROUTE_POLL_S, SERVER_TIMEOUT_S, WORLD_GRACE_S, Clock
from robot_agent.machine import Due, Outstanding, RobotMachine

log = logging.getLogger("robot")
WORLD_GONE = object()
WORLD_BACK = object()
FAILED = object()  # answering a wake raised on the Zenoh thread: the main thread re-raises
BRAIN_FAILED = object()  # the brain failed and the world was told: the process ends
SIGNALLED = object()  # SIGTERM came: the main thread wakes to run its handler (protocol.process)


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
        world_grace_s: float = WORLD_GRACE_S,
    ):
        self.session = session
        self.machine = RobotMachine(
            scenario,
            keys,
            robot_id,
            secrets.randbits(31),
            restarts,
            server_timeout_s,
            clock,  # a new boot each start
        )
        self.inbox: queue.Queue = queue.Queue()
        wake_main_on_sigterm(lambda: self.inbox.put(SIGNALLED))  # it waits on the inbox untimed
        self.world_grace_s = world_grace_s  # how long an unreachable world may stay away
        self.reply_handle = None  # lockstep: the replies to the request out
        self.fault_alloc_mib = 0
        self.hog = None
        self.failure: BaseException | None = None
        # one wake at a time, whichever thread delivers it; re-entrant, because a get's
        # end (its drop callback) may run inside ``get`` itself when no server is there
        self.lock = threading.RLock()
        self.answering = False
        self.reply_woke = False  # a reply came in while a wake was being answered
        self.closed = False
        s = session
        self.pub = s.declare_publisher(keys.cmd(robot_id), express=True, congestion_control=congestion(clock))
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
        self.token = s.liveliness().declare_token(keys.alive_robot(robot_id, self.machine.boot_id))

    @property
    def counters(self) -> dict:
        return self.machine.counters

    @property
    def wait_for_replies(self) -> bool:
        return self.machine.wait_for_replies

    def _wait_for_server(self, timeout_s: float) -> None:
        """A get with no matching queryable returns at once, empty, and a put with no known
        subscriber goes nowhere: wait until both routes exist."""
        deadline = time.monotonic() + timeout_s

        def routed() -> bool:
            return self.querier.matching_status.matching and self.pub.matching_status.matching

        while not routed() and time.monotonic() < deadline:
            time.sleep(ROUTE_POLL_S)

    def _world_liveliness(self, sample) -> None:
        self.inbox.put(WORLD_GONE if sample.kind == zenoh.SampleKind.DELETE else WORLD_BACK)

    def close(self) -> None:
        with self.lock:
            self.closed = True  # a query that ends with the session wakes nothing
        undeclare(self.token, self.sub, self.world_sub, self.querier, self.pub)

    def report(self) -> dict:
        return self.machine.report()

    # -- lockstep: the main thread answers ---------------------------------------------
    def run(self, fault_alloc_mib: int = 0) -> None:
        """Answer wakes until the world is gone for good."""
        self.fault_alloc_mib = fault_alloc_mib
        while True:
            fields = self._next_wake()
            if fields is WORLD_GONE:
                return
            with self.lock:
                self._answer(fields)

    def _next_wake(self) -> dict | object:
        """The newest valid wake's fields (older ones are stale; every malformed one is
        counted), or WORLD_GONE once the world has been away longer than the grace period.
        Paced, wakes are answered as they come and this returns only WORLD_GONE."""
        newest, gone_since = None, None
        while True:
            timeout = None if gone_since is None else max(0.0, gone_since + self.world_grace_s - time.monotonic())
            try:
                got = self.inbox.get(timeout=timeout) if newest is None else self.inbox.get_nowait()
            except queue.Empty:
                return newest if newest is not None else WORLD_GONE  # (the grace ran out)
            if got is FAILED:
                raise self.failure
            if got is BRAIN_FAILED:
                return WORLD_GONE
            if got is SIGNALLED:
                continue  # the signal's handler has run by now (it raises SystemExit)
            if got is WORLD_GONE or got is WORLD_BACK:
                gone_since = (gone_since or time.monotonic()) if got is WORLD_GONE else None
                continue
            fields = self.machine.valid_wake(got)
            if fields is None:
                continue
            if newest is not None:
                self.counters["dropped_wakes"] += 1
            newest = fields

    def _receive(self) -> Due:
        """Lockstep: the first valid reply to the request out, or none by its timeout."""
        for reply in self.reply_handle:
            got = self._interpret(reply)
            if got is not None:
                return got
        return 0, None

    def _interpret(self, reply) -> Due | None:
        if reply.ok is not None:
            return self.machine.reply_ok(reply.ok.payload.to_bytes())
        return self.machine.reply_error(reply.err.payload.to_bytes().decode(errors="replace"))

    # -- paced: wakes and replies answered on the Zenoh thread ---------------------------
    def _on_wake(self, sample) -> None:
        self._guarded(self._answer_valid, sample.payload.to_bytes())

    def _answer_valid(self, payload: bytes) -> None:
        fields = self.machine.valid_wake(payload)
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

    def _took(self, request: Outstanding, reply) -> None:
        """A reply (None: the query ended) to ``request``; the first valid one, or the
        end without one (no answer), wakes the brain."""
        if self.machine.outstanding is not request:
            return  # answered already: this is the query's end, or a second reply
        got = self.machine.no_answer() if reply is None else self._interpret(reply)
        if self.machine.took(request, got):
            self.reply_woke = True
            if not self.answering:  # else the wake being answered takes it up when done
                self._answer(None)

    # -- both ---------------------------------------------------------------------------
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
                self._answer_one(self.machine.reply_wake(), self_woken=True)
        finally:
            self.answering = False

    def _answer_one(self, fields: dict, self_woken: bool) -> None:
        if self.fault_alloc_mib and self.hog is None:  # fault injection: a brain that bloats
            self.hog = bytearray(self.fault_alloc_mib * 1024 * 1024)
        if self.machine.awaiting_reply(fields["sent_tick"]):
            self.machine.took(self.machine.outstanding, self._receive())
        self._do(self.machine.answer(fields, self_woken))
        if self.machine.fault is not None:
            self.inbox.put(BRAIN_FAILED)

    def _do(self, actions: list[Action]) -> None:
        for action in actions:
            if isinstance(action, Publish):
                self.pub.put(action.payload)
            elif self.wait_for_replies:
                self.reply_handle = self.querier.get(payload=action.payload)
            else:
                self._send(action.payload)

    def _send(self, request: bytes) -> None:
        """Paced: send a request whose reply (or its absence) wakes the brain here; its
        end may come inside ``get`` itself."""
        out = self.machine.outstanding
        self.querier.get(
            direct(lambda reply: self._guarded(self._took, out, reply), lambda: self._guarded(self._took, out, None)),
            payload=request,
        )
