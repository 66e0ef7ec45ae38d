"""The robot node's rules as a state machine: wakes and replies in, answers out.

It holds the brain, the request it has out (if any) and a reply not due yet;
it checks each wake, attaches the server's reply (or its absence) to the wake
it is due at, steps the brain and says what to send: the answer to the world
(``Publish``) and, when the brain asked, the request to the server (``Query``),
in the order the clock needs. It never touches the network, threads or time:
the shell (``robot_agent.node``) carries the actions out and feeds the replies
back.
"""

from __future__ import annotations

import logging
from typing import NamedTuple

from protocol import codec
from protocol.actions import Action, Publish, Query
from protocol.exchange import arrival_tick, lost_reply_tick
from protocol.judge import FAILED, OVER_MEMORY, BrainFault, Judge
from protocol.keys import Keys
from protocol.links import LOST, LinkLayer
from protocol.messages import Observation, ServerReply
from protocol.rejections import Rejections
from protocol.scenario import Scenario
from protocol.seeds import robot_rng
from protocol.timing import Clock
from robot_agent.registry import make_brain

log = logging.getLogger("robot")
TIMEOUT = "Timeout"  # zenoh's error reply when a query's timeout ran out: no answer
Due = tuple[int, ServerReply | None]  # (the tick a reply is due, the reply; None: none came)
ONE_OFF_EVENTS = {"arrived": False, "picked_up": False, "density": 0, "delivered": False}


class Outstanding(NamedTuple):
    """A request the brain made that has no answer yet."""

    tick: int  # when it reaches the server (lost on the way: when it was sent)
    trip: int
    sent: bool  # False: the link layer lost it, no answer will come


class RobotMachine:
    def __init__(
        self,
        scenario: Scenario,
        keys: Keys,
        robot_id: int,
        boot_id: int,
        restarts: int = 0,
        server_timeout_s: float = 1.0,
        clock: Clock = Clock.LOCKSTEP,
    ):
        self.keys = keys
        self.robot_id = robot_id
        self.boot_id = boot_id  # the wire's: a random nonce, so one boot's messages are not another's
        # the brain's: as in process, 0 at the start and one more at each restart; its
        # requests name it, and go out under the wire's nonce
        self.brain_boot = restarts
        self.fault: dict | None = None  # the judge's verdict on this brain, once it failed
        # lockstep: a due reply is waited for (the server answered at the tick's end, so it
        # is on its way); paced: a robot never stalls its wake on the server, and a reply
        # not in yet is attached to a later wake (the brain holds in the nest meanwhile)
        self.wait_for_replies = clock == Clock.LOCKSTEP
        rng = robot_rng(scenario, robot_id, restarts)
        self.brain = make_brain(scenario, robot_id, rng, restarts)
        self.judge = Judge(scenario, restarts)
        self.links = LinkLayer(
            scenario.params.faults, scenario.seed, scenario.robots, scenario.params.world.tick_s, ("uploads",)
        )
        self.links.restart("uploads", robot_id, restarts)
        self.outstanding: Outstanding | None = None
        self.stash: Due | None = None  # a reply not due yet
        self.last_wake: dict | None = None  # the newest wake's fields, for a reply's wake
        # paced, while a reply is out the world wakes the brain only after this long
        self.reply_wait_ticks = 2 * round(server_timeout_s / scenario.params.world.tick_s) + 1
        # the batch out, as (trip, visits), until a reply acknowledges it; and the newest
        # trip whose batch was counted as sent (a batch is resent under its own trip)
        self.batch_out: tuple[int, int] | None = None
        self.counted_trip = -1
        self.counters = {
            "wakes": 0,
            "dropped_wakes": 0,
            "rejected": 0,
            "requests": 0,
            "server_lost": 0,
            "sent_visits": 0,  # the visits of every batch this boot sent, each batch once
            "acked_batches": 0,
            "acked_visits": 0,  # of those, the ones the server acknowledged
            "reply_wakes": 0,
            "memory_errors": 0,
        }
        self.rejections = Rejections(log)

    # -- what comes in ------------------------------------------------------------------
    def valid_wake(self, payload: bytes) -> dict | None:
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

    def reply_ok(self, payload: bytes) -> Due | None:
        """A reply as (due tick, reply); None for a malformed one (counted)."""
        try:
            fields = codec.decode("reply", payload)
        except codec.ProtocolError as exc:
            self.counters["rejected"] += 1
            self.rejections.note(exc.reason, f"reply: {exc}")
            return None
        return fields["deliver_tick"], codec.as_message(ServerReply, fields)

    def reply_error(self, text: str) -> Due:
        """An error reply: a lost message or a timeout is no answer; any other is the
        server's refusal, which the brain gets at once."""
        if text.startswith("link-loss") or text == TIMEOUT:
            return self.no_answer()
        trip = self.outstanding.trip if self.outstanding is not None else 0
        return 0, ServerReply(self.robot_id, trip, False, error=text[:200])

    def no_answer(self) -> Due:
        """The absence of an answer, noticed when the reply was due."""
        tick = self.outstanding.tick if self.outstanding is not None else 0
        return lost_reply_tick(tick), None

    def awaiting_reply(self, now_tick: int) -> bool:
        """Lockstep: whether the reply to a sent request is due at this wake (the shell
        then waits for it and hands it to ``took``)."""
        o = self.outstanding
        return self.wait_for_replies and o is not None and o.sent and now_tick > o.tick

    def took(self, request: Outstanding | None, got: Due | None) -> bool:
        """A reply (or the end without one) to ``request``; True if it ends that request.
        A malformed reply (None) ends nothing: another reply or the end may follow."""
        if got is None or request is None or self.outstanding is not request:
            return False
        self.outstanding, self.stash = None, got
        return True

    # -- answering ------------------------------------------------------------------------
    def reply_wake(self) -> dict:
        """Paced: the wake a reply gives, the last observation at the reply's due tick,
        its one-off events taken."""
        tick = max(self.last_wake["tick"], self.stash[0])
        return {**self.last_wake, "tick": tick, "sent_tick": tick, **ONE_OFF_EVENTS}

    def answer(self, fields: dict, self_woken: bool) -> list[Action]:
        """Step the brain on a wake: the answer for the world and, when the brain made a
        request, the query for the server, in the order the clock needs."""
        self.last_wake = fields
        obs = self._with_reply(codec.as_message(Observation, fields))
        try:
            cmd = self.judge.ask(self.brain, obs)
        except BrainFault as fault:  # the world is told at this tick; the process then ends
            self.fault = fault.as_row()
            log.error("%s", fault)
            cmd = FAILED
        request_tick, request = -1, None
        if cmd.request is not None:
            req = cmd.request._replace(boot_id=self.boot_id)
            self._count_batch(req)
            request_tick, request = self._request(req, fields["sent_tick"])
        if not self.wait_for_replies and self.outstanding is not None and self.outstanding.sent:
            # the reply wakes the brain: the world need not look in every tick meanwhile
            cmd = cmd._replace(wake_tick=max(cmd.wake_tick, obs.tick + self.reply_wait_ticks))
        answer = Publish(
            self.keys.cmd(self.robot_id),
            codec.encode(
                "cmd",
                cmd,
                robot_id=self.robot_id,
                boot_id=self.boot_id,
                tick=obs.tick,
                request_tick=request_tick,
                trips=getattr(self.brain, "trip", 0),
                queue_fill=min(max(getattr(self.brain, "queue_fill", 0), 0), codec.MAX_BATCH),
                self_woken=self_woken,
            ),
        )
        if request is None:
            return [answer]
        # lockstep: the request first, so it is at the server when the tick ends; paced:
        # the answer first, the world is waiting for it and the server is not
        query = Query(self.keys.upload(self.robot_id), request)
        return [query, answer] if self.wait_for_replies else [answer, query]

    def _with_reply(self, obs: Observation) -> Observation:
        """Attach the server's reply (or its absence) once it is due at this wake."""
        if self.outstanding is not None and not self.outstanding.sent:
            # a lost message's absence is noticed when its reply would be due
            self.outstanding, self.stash = None, self.no_answer()
        if self.stash is None or self.stash[0] > obs.tick:
            return obs
        reply, self.stash = self.stash[1], None
        if reply is None:
            self.counters["server_lost"] += 1
            return obs._replace(server_lost=True)
        if reply.acked and self.batch_out is not None and reply.trip == self.batch_out[0]:
            self.counters["acked_batches"] += 1  # the server stored it: counted here once
            self.counters["acked_visits"] += self.batch_out[1]
            self.batch_out = None
        return obs._replace(reply=reply)

    def _count_batch(self, req) -> None:
        """What the store may hold of this boot: the audit checks it against the ledger."""
        if req.batch and req.trip > self.counted_trip:
            self.counted_trip = req.trip
            self.counters["sent_visits"] += len(req.batch)
            self.batch_out = (req.trip, len(req.batch))

    def _request(self, req, sent_tick: int) -> tuple[int, bytes | None]:
        """(the tick the request reaches the server, its payload); (-1, None) when the
        link layer loses it: nothing is sent, no answer will come."""
        self.counters["requests"] += 1
        delay = self.links.decide("uploads", self.robot_id)
        if delay is LOST:
            self.outstanding = Outstanding(sent_tick, req.trip, sent=False)
            return -1, None
        # when it reaches the server: the world's tick now (a late wake's own tick is
        # older), plus the link's delay; the in-process engine does the same
        tick = arrival_tick(sent_tick, delay)
        self.outstanding = Outstanding(tick, req.trip, sent=True)
        return tick, codec.encode("request", req, tick=tick)

    def ran_out_of_memory(self, cap_mib: int) -> None:
        """The process's memory cap (RLIMIT_DATA) was reached outside a step: the verdict a
        step's MemoryError gets, at the last tick it was woken (unless it failed before)."""
        if self.fault is None:
            tick = self.last_wake["tick"] if self.last_wake else 0
            cause = f"its process ran over its memory cap of {cap_mib} MiB (RLIMIT_DATA)"
            self.fault = BrainFault(self.robot_id, self.brain_boot, tick, OVER_MEMORY, cause).as_row()

    def report(self) -> dict:
        c = self.counters
        return {
            "robot_id": self.robot_id,
            "boot_id": self.boot_id,
            **c,
            **self.links.counters,
            "pending_visits": c["sent_visits"] - c["acked_visits"],
            **({"brain_fault": self.fault} if self.fault is not None else {}),
        }
