"""The world node's rules as a state machine: decoded events in, actions out.

It holds the world core and everything the node knows of the swarm: which
process is bound to each robot id (one liveliness token at a time), which wake
each robot must answer, the answers that wait for their tick, what the server
was told, the latencies and the events for telemetry. It never touches the
network or the clock: the shell (``world.node``) passes in what arrived and
when, and carries out the ``Publish`` actions it returns. Lockstep and paced
differ only in which answers a tick waits for, which the shell decides.

One file of ~370 lines: its rules (who is bound, which answer counts, what the
server is told, the record) all read and write the one table of bound processes
and expected answers, and split apart they would hand it around.
"""

from __future__ import annotations

import logging
from collections import Counter
from typing import Any

from protocol import codec
from protocol.actions import Publish
from protocol.exchange import in_robot_order
from protocol.judge import FAILED_STATE
from protocol.keys import Keys
from protocol.links import LinkLayer
from protocol.messages import Command, Observation
from protocol.record import build_record
from protocol.rejections import Rejections
from protocol.scenario import Scenario
from protocol.seeds import LAYOUT, WORLD, streams
from protocol.timing import REWAKE_S, Clock
from world.core import World
from world.events import CmdArrived, Event, RobotToken
from world.latency import Latencies
from world.telemetry import Telemetry

log = logging.getLogger("world")
MAX_WAITING_TOKENS = 4  # per robot id, whatever is declared
MAX_LIVES = 10_000  # the record's deaths and returns: a flapping link must not grow it for ever


LIVE_EVERY_S = 0.1  # the telemetry's latency percentiles, at most ten times a wall second


class WorldMachine:
    def __init__(self, scenario: Scenario, keys: Keys, clock: Clock, controller: dict[str, Any] | None = None):
        self.scenario = scenario
        self.reach = scenario.reach_m  # how far out a target may lie (the judge's bound)
        self._live: dict[str, float] = {}  # the latest answers' percentiles, and when they were taken
        self._live_at = -LIVE_EVERY_S
        self.controller = dict(controller or {})  # the record's controller fields: the launcher's to resolve
        self.keys = keys
        self.clock = clock
        self.dt = scenario.params.world.tick_s
        rngs = streams(scenario)
        self.links = LinkLayer(
            scenario.params.faults, scenario.seed, scenario.robots, self.dt, ("observations", "commands")
        )
        self.world = World(scenario, rngs[LAYOUT], rngs[WORLD], self.links)
        self.observed = Telemetry(self.world)  # what observers are told
        self.counters: Counter[str] = Counter()
        self.rejections = Rejections(log)
        self.boots: dict[int, int] = {}  # robot -> boot id of its live process (its one token)
        # robot -> boots whose tokens came while another was bound: one is taken up only
        # once the bound token has gone (a reboot whose old lease had not run out yet)
        self.waiting: dict[int, list[int]] = {}
        self.bound: set[tuple[int, int]] = set()  # every (robot, boot) this run bound
        self.answered: dict[int, int] = {}  # robot -> tick of its newest answer to a wake
        self.heard: set[tuple[int, int]] = set()  # (robot, boot) that answered at least once
        self.started = False  # the clock has started
        self.server_up = False
        self.latencies = Latencies(self.dt)
        self.events: list[list[Any]] = []  # for the next telemetry
        self.expect: dict[int, int] = {}  # robot -> tick of the wake it must answer
        self.announced: dict[int, set[int]] = {}  # tick -> robots whose request reaches then
        self.parked: dict[int, tuple[int, Command]] = {}  # robot -> a self-woken answer's tick
        self.brain_info: dict[int, tuple[int, int, float]] = {}  # trips, queue fill, last heard
        self.lives: list[list] = []  # each robot death and return, the first MAX_LIVES
        self.failed: set[int] = set()  # robots whose brains failed, heard between ticks

    # -- the swarm ------------------------------------------------------------------
    @property
    def swarm_up(self) -> bool:
        return len(self.boots) == self.scenario.robots and self.server_up

    def missing(self) -> list[int]:
        return sorted(set(range(self.scenario.robots)) - set(self.boots))

    def silent(self) -> list[int]:
        """Live robots whose bound process never answered a wake."""
        return sorted(
            rid for rid, boot in self.boots.items() if (rid, boot) not in self.heard and self.world.alive[rid]
        )

    # -- events ---------------------------------------------------------------------
    def handle(self, event: Event, now: float, answers: dict[int, Command] | None = None) -> None:
        """Take one event up at ``now``. ``answers`` collects the answers a lockstep tick
        waits for; without it (paced, or between ticks) an answer applies at once."""
        if isinstance(event, CmdArrived):
            self._on_cmd(event, now, answers)
        elif isinstance(event, RobotToken):
            self._on_token(event.key, event.present)
        else:
            self.server_up = event.present
            self.events.append([self.world.tick, "server-up" if self.server_up else "server-down", -1])

    def _on_cmd(self, event: CmdArrived, now: float, answers: dict[int, Command] | None) -> None:
        try:
            rid = self.keys.robot_of(event.key)
            fields = codec.decode("cmd", event.payload)
            self._check_answer(rid, fields)
        except (codec.ProtocolError, ValueError) as exc:
            reason = getattr(exc, "reason", "key")
            self.counters["rejected.cmd"] += 1
            self.counters[f"rejected.cmd.{reason}"] += 1
            self.rejections.note(reason, f"cmd on {event.key}: {exc}")
            return
        self.counters["cmds"] += 1
        self.heard.add((rid, fields["boot_id"]))
        self.brain_info[rid] = (fields["trips"], fields["queue_fill"], now)
        cmd = codec.command_from(fields)
        if cmd.state == FAILED_STATE and answers is None:  # paced, or late: the conductor's to rule on
            self.failed.add(rid)
            self.parked.pop(rid, None)
            self.world.kill(rid)  # its body stops for good, as at a lockstep tick's Fail
            return
        if fields["self_woken"]:  # paced: woken by the server's reply, not by a wake
            self.counters["cmds_self_woken"] += 1
            self._park_or_apply(fields["tick"], rid, cmd)
            return
        self.parked.pop(rid, None)  # a robot's answers arrive in order: this one is newer
        self.latencies.answered(rid, event.arrived, now, self.world.tick)
        if fields["request_tick"] >= 0 and self.clock == Clock.LOCKSTEP:  # for its tick end
            self.announced.setdefault(fields["request_tick"], set()).add(rid)
        if answers is not None and self.expect.get(rid) == fields["tick"]:
            answers[rid] = cmd
            del self.expect[rid]
        else:  # a late answer (paced, or after a stall): it applies now
            self.counters["late"] += answers is not None
            self.world.command(rid, cmd)

    def _check_answer(self, rid: int, fields: dict) -> None:
        """What a cmd must be beyond its schema: from the robot's bound process, for a
        target inside the arena, and (unless self-woken) the first answer to a wake sent."""
        if fields["robot_id"] != rid or self.boots.get(rid) != fields["boot_id"]:
            raise codec.ProtocolError(
                "impostor", f"cmd of robot {fields['robot_id']} boot {fields['boot_id']} on robot {rid}'s key"
            )
        target, half = fields["target"], self.reach
        if target is not None and not (abs(target[0]) <= half and abs(target[1]) <= half):
            raise codec.ProtocolError("out-of-arena", f"target {target} outside the arena")
        if fields["self_woken"]:
            if self.clock == Clock.LOCKSTEP:
                raise codec.ProtocolError("self-woken", "answers no wake; in lockstep a reply comes with the next wake")
            return
        if fields["tick"] > self.world.tick:
            raise codec.ProtocolError("future", f"answers tick {fields['tick']}, the world is at {self.world.tick}")
        if fields["tick"] <= self.answered.get(rid, -1):
            raise codec.ProtocolError("duplicate", f"robot {rid} answered tick {self.answered[rid]} already")
        self.answered[rid] = fields["tick"]

    def _on_token(self, key: str, present: bool) -> None:
        """A robot id is bound to one token at a time: a second one is refused (counted,
        kept waiting) and changes nothing; only the bound token's going is a death
        (before the clock: that robot is not up yet), after which a waiting token is
        taken up as the reboot."""
        parsed = _robot_token(key, self.world.n)
        if parsed is None:
            self.counters["rejected.alive"] += 1
            return
        rid, boot = parsed
        waiting = self.waiting.setdefault(rid, [])
        bound = self.boots.get(rid)
        if present and bound is None:
            self._bind(rid, boot)
        elif present and bound != boot:
            self.counters["rejected.alive.duplicate"] += 1
            if boot not in waiting and len(waiting) < MAX_WAITING_TOKENS:
                waiting.append(boot)
        elif not present and bound == boot:
            self._unbind(rid)
            if waiting:
                self._bind(rid, waiting.pop(0))
        elif not present and boot in waiting:
            waiting.remove(boot)

    def _bind(self, rid: int, boot: int) -> None:
        if self.started and not self.world.alive[rid]:  # a body that was killed: its reboot
            self.world.revive(rid)
            self.counters["revives"] += 1
            self._life("revive", rid)
        self.boots[rid] = boot
        self.bound.add((rid, boot))
        self.answered.pop(rid, None)

    def _unbind(self, rid: int) -> None:
        if self.started:
            self.kill(rid, "died")
        else:  # a link lost before the clock: that robot is not up yet
            del self.boots[rid]
            self.counters["startup_drops"] += 1

    def _life(self, what: str, rid: int) -> None:
        """A robot's death or return: for the dashboard, and (bounded) for the record."""
        self.events.append([self.world.tick, what, rid])
        if len(self.lives) < MAX_LIVES:
            self.lives.append([self.world.tick, what, rid])

    def kill(self, rid: int, why: str) -> None:
        """Mark a robot dead: its body stops and drops what it carries."""
        self.parked.pop(rid, None)
        self.boots.pop(rid, None)
        self.world.kill(rid)
        self.latencies.sent.pop(rid, None)
        self.counters["deaths"] += 1
        self._life(why, rid)

    def _park_or_apply(self, tick: int, rid: int, cmd: Command) -> None:
        """A self-woken answer applies at its tick (the reply's due tick), not before; a
        robot has at most one waiting (a newer answer replaces it)."""
        if tick > self.world.tick:
            self.parked[rid] = (tick, cmd)
        else:
            self.parked.pop(rid, None)
            self.world.command(rid, cmd)

    def apply_parked(self) -> None:
        for rid in sorted(r for r, (tick, _) in self.parked.items() if tick <= self.world.tick):
            self.world.command(rid, self.parked.pop(rid)[1])

    # -- the server's questions ---------------------------------------------------------
    def truth(self, payload: bytes) -> bytes:
        """Ground truth for every robot a query names, with when its body last stood in each
        cell the query asks of it (raises ProtocolError, counted). Read-only: the shell may
        call it from another thread while the world steps."""
        try:
            query = codec.decode("truth_query", payload)
            w = self.world
            asked = dict(query["cells"])
            unknown = [rid for rid in (*query["robot_ids"], *asked) if rid >= w.n]
            if unknown:
                raise codec.ProtocolError("unknown-robot", f"no robot {unknown[0]} in this run")
        except codec.ProtocolError:
            self.counters["rejected.truth"] += 1
            raise
        rows = []
        for rid in query["robot_ids"]:
            z, cells = complex(w.z[rid]), asked.get(rid, ())
            alive, boot, visit = bool(w.alive[rid]), self.boots.get(rid, -1), int(w.nest_visits[rid])
            passed = w.trails.last_in(rid, cells)
            rows.append((rid, z.real, z.imag, w.counts_as_nest(rid), alive, boot, visit, passed))
        return codec.encode("truth", {"tick": w.tick, "robots": rows})

    def end_of_tick(self, tick: int, requesters: list[int]) -> bytes:
        """The lockstep end of ``tick`` for the server: who asked, may upload, and in which
        of its nest visits."""
        w = self.world
        return codec.encode(
            "tick_end",
            {
                "tick": tick,
                "time_s": tick * self.dt,
                "requests": [
                    [rid, w.can_upload(rid), self.boots.get(rid, -1), int(w.nest_visits[rid])] for rid in requesters
                ],
            },
        )

    def tick_done(self, payload: bytes, tick: int) -> bool:
        """Whether the server's reply says ``tick`` is handled (a bad one is counted)."""
        try:
            return codec.decode("tick_done", payload)["tick"] == tick
        except codec.ProtocolError:
            self.counters["rejected.tick_done"] += 1
            return False

    # -- ticks --------------------------------------------------------------------------
    def start(self) -> dict[int, Observation]:
        """Start the clock: the first wakes."""
        self.started = True
        return self.world.observe_all()

    def wake(self, observations: dict[int, Observation], now: float) -> dict[int, Publish]:
        """The wakes to send to the live bound brains, in robot-id order."""
        out = {}
        for rid in sorted(observations):
            if rid not in self.boots:
                continue
            out[rid] = Publish(self.keys.wake(rid), codec.encode("wake", observations[rid], sent_tick=self.world.tick))
            self.world.await_answer(rid)
            self.expect[rid] = observations[rid].tick
            self.latencies.sent[rid] = now
        self.counters["wakes"] += len(out)
        return out

    def waiting_for(self, woken: set[int], answers: dict[int, Command]) -> set[int]:
        """Which of the woken robots a lockstep tick still waits for."""
        return {r for r in woken if r not in answers and r in self.boots}

    def rewake_overdue(self, now: float) -> None:
        """Robots woken over ``REWAKE_S`` ago and still unheard are woken again next tick:
        a wake or its answer lost on the way (a congested link drops, paced) would
        otherwise leave the robot waiting for a wake and the world for its answer."""
        for rid in sorted(r for r, sent in self.latencies.sent.items() if now - sent > REWAKE_S):
            del self.latencies.sent[rid]
            if self.world.alive[rid]:
                self.world.rewake(rid)
                self.counters["rewakes"] += 1

    def stall(self, rids: set[int]) -> None:
        """Brains that did not answer in time: their bodies coast to a stop."""
        for rid in sorted(rids):
            self.expect.pop(rid, None)
            self.world.stall(rid)
            self.counters["stalls"] += 1
            self.events.append([self.world.tick, "stall", rid])

    def requesters(self, tick: int) -> list[int]:
        """The robots whose requests the server must handle at the end of ``tick``."""
        return in_robot_order(self.announced.pop(tick, ()))

    def check_conservation(self) -> None:
        if not self.world.resources_conserved():
            self.counters["conservation_violations"] += 1

    def take_failed(self) -> tuple[int, ...]:
        """The robots whose brains were heard failing since last asked (asked every tick:
        nothing made when none did)."""
        if not self.failed:
            return ()
        failed, self.failed = tuple(sorted(self.failed)), set()
        return failed

    # -- what observers see -------------------------------------------------------------
    def telemetry(self, now: float, wall_s: float, done: bool = False) -> Publish:
        # the live figures are of the latest answers (the record has the whole run's);
        # their percentiles at most LIVE_EVERY_S apart: a fast lockstep run sends a frame
        # each simulated second, many a wall second
        if done or now - self._live_at >= LIVE_EVERY_S:
            self._live, self._live_at = self.latencies.live(), now
        counters = {**self.counters, **self._live}
        msg = self.observed.message(self.events, self.brain_info, counters, now, wall_s, done)
        self.events = []
        return Publish(self.keys.telemetry, codec.encode("telemetry", msg))

    def progress(self, done: bool = False) -> dict[str, Any]:
        w = self.world
        return {"tick": w.tick, "time_s": w.tick * self.dt, "delivered": w.delivered, "done": done}

    def record(self, wall_s: float, paced_figures: dict[str, Any] | None = None) -> dict[str, Any]:
        w = self.world
        counters, harness = dict(self.counters), f"distributed-{self.clock}"
        record = build_record(
            self.scenario, **w.outcome(), wall_s=wall_s, counters=counters, harness=harness, controller=self.controller
        )
        record["counters"].update(self.links.counters)
        record["counters"].update(
            {
                **self.latencies.summary(),
                # a bound process that never answered: a swarm that was not there (a token
                # declared by something that is not a robot, say) is no conserved run
                "silent_robots": len(self.silent()),
                "conserved": bool(w.resources_conserved()) and not self.silent(),
                "drops": w.tally.drops,
                **(paced_figures or {}),
            }
        )
        # every (robot, boot) the world bound: the server's store may hold uploads of these
        # only (the launcher's audit checks)
        record["bound_boots"] = sorted([rid, boot] for rid, boot in self.bound)
        record["lives"] = self.lives  # [tick, died | replaced | revive, robot], in order
        return record


def _robot_token(key: str, robots: int) -> tuple[int, int] | None:
    """(robot, boot) of a token key, or None for one that names no robot of this run."""
    parts = key.split("/")
    try:
        rid, boot = int(parts[-2]), int(parts[-1])
    except (ValueError, IndexError):
        return None
    if not 0 <= rid < robots or not 0 <= boot < 2**31:
        return None
    return rid, boot
