"""The world node: the world core carried over Zenoh.

It owns the clock, ground truth and the bodies; wakes each brain with an
observation (``robot/<id>/wake``) and applies the set-points it answers with
(``robot/<id>/cmd``). In ``lockstep`` each tick waits for every brain it woke
(a silent one is stalled and its body coasts to a stop) and, when requests
were made, for the server's end of tick; in ``paced`` the clock runs at K x
real time and late answers apply on the next tick. Zenoh callbacks only queue
what they receive: the world is touched by the main thread alone, except for
the read-only ground-truth queryable.
"""

from __future__ import annotations

import logging
import queue
import time
from collections import Counter, deque
from itertools import islice
from typing import Any

import numpy as np
import zenoh

from protocol import codec
from protocol.exchange import in_robot_order
from protocol.keys import Keys
from protocol.links import LinkLayer
from protocol.messages import Command
from protocol.process import MachineLoad, settle_heap
from protocol.record import build_record, write_json
from protocol.rejections import Rejections
from protocol.scenario import Scenario
from protocol.seeds import LAYOUT, WORLD, streams
from protocol.session import counting_memory_errors, direct
from protocol.timing import (
    LOCKSTEP_DEADLINE_S,
    SERVER_WAIT_S,
    TELEMETRY_PERIOD_S,
    WORLD_STARTUP_S,
    Clock,
)
from world.core import NEVER, World

log = logging.getLogger("world")
LATENCY_SAMPLES = 100_000  # a bounded reservoir of wake-to-answer latencies
LIVE_LATENCY_SAMPLES = 1_000


class WorldNode:
    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        scenario: Scenario,
        clock: str,
        speed: float = 1.0,
        deadline_s: float = LOCKSTEP_DEADLINE_S,
        startup_s: float = WORLD_STARTUP_S,
        server_wait_s: float = SERVER_WAIT_S,
        progress_path: str | None = None,
    ):
        self.session = session
        self.keys = keys
        self.scenario = scenario
        self.clock = clock
        self.speed = speed
        self.deadline_s = deadline_s
        self.startup_s = startup_s
        self.server_wait_s = server_wait_s
        self.progress_path = progress_path
        rngs = streams(scenario.seed, scenario.robots)
        self.links = LinkLayer(
            scenario.params.faults,
            scenario.seed,
            scenario.robots,
            scenario.params.world.tick_s,
            ("observations", "commands"),
        )
        self.world = World(scenario, rngs[LAYOUT], rngs[WORLD], self.links)
        self.dt = scenario.params.world.tick_s
        self.max_ticks = round(scenario.time_limit_s / self.dt)
        self.inbox: queue.Queue = queue.Queue()
        self.counters: Counter[str] = Counter()
        self.boots: dict[int, int] = {}  # robot -> boot id of its live process (its one token)
        # robot -> boots whose tokens came while another was bound: one is taken up only
        # once the bound token has gone (a reboot whose old lease had not run out yet)
        self.waiting: dict[int, list[int]] = {}
        self.bound: set[tuple[int, int]] = set()  # every (robot, boot) this run bound
        self.answered: dict[int, int] = {}  # robot -> tick of its newest answer to a wake
        self.heard: set[tuple[int, int]] = set()  # (robot, boot) that answered at least once
        self.rejections = Rejections(log)
        self.started = False  # the clock has started
        self.server_up = False
        self.woken_at: dict[int, float] = {}
        self.latencies: deque[float] = deque(maxlen=LATENCY_SAMPLES)
        self.latency_ticks: deque[int] = deque(maxlen=LATENCY_SAMPLES)  # the tick of each
        self.handled_latencies: deque[float] = deque(maxlen=LATENCY_SAMPLES)  # to taken up
        # paced: how late each tick's wakes went out against the clock's schedule (the
        # latest ticks', and the whole run's worst)
        self.tick_lags: deque[float] = deque(maxlen=LATENCY_SAMPLES)
        self.tick_lag_max = 0.0
        self.events: list[list[Any]] = []
        self.expect: dict[int, int] = {}  # robot -> tick of the wake it must answer
        self.announced: dict[int, set[int]] = {}  # tick -> robots whose request reaches then
        self.parked: dict[int, tuple[int, Command]] = {}  # robot -> a self-woken answer's tick
        self.brain_info: dict[int, tuple[int, int, float]] = {}  # trips, queue fill, last heard
        self.last_telemetry = 0.0
        self.t0 = time.perf_counter()
        self._declare()

    # -- zenoh ----------------------------------------------------------------
    def _declare(self) -> None:
        s, k = self.session, self.keys
        self.token = s.liveliness().declare_token(k.alive_world)
        # express: a wake or an answer goes out at once, not batched with what follows it
        self.wake_pubs = {i: s.declare_publisher(k.wake(i), express=True) for i in range(self.scenario.robots)}
        self.telemetry_pub = s.declare_publisher(k.telemetry)
        # an answer's latency ends when it reaches this process, not when the main thread
        # (perhaps busy stepping the world) takes it up: within the tick that makes no odds
        self.cmd_sub = s.declare_subscriber(
            k.cmd_all,
            direct(
                counting_memory_errors(
                    self.counters,
                    lambda sample: self.inbox.put(
                        ("cmd", str(sample.key_expr), (sample.payload.to_bytes(), time.perf_counter()))
                    ),
                )
            ),
        )
        self.alive_sub = s.liveliness().declare_subscriber(
            k.alive_robots,
            lambda sample: self.inbox.put(("robot-alive", str(sample.key_expr), sample.kind)),
            history=True,
        )
        self.server_sub = s.liveliness().declare_subscriber(
            k.alive_server, lambda sample: self.inbox.put(("server-alive", "", sample.kind)), history=True
        )
        self.truth_q = s.declare_queryable(k.truth, direct(counting_memory_errors(self.counters, self._answer_truth)))

    def _answer_truth(self, query: zenoh.Query) -> None:
        """Ground truth for the server, at any time (also while the main loop waits): one
        query names every robot whose requests the server has at hand."""
        try:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            rids = codec.decode("truth_query", payload)["robot_ids"]
            w = self.world
            unknown = [rid for rid in rids if rid >= w.n]
            if unknown:
                raise codec.ProtocolError("unknown-robot", f"no robot {unknown[0]} in this run")
            rows = []
            for rid in rids:
                z = complex(w.z[rid])
                rows.append((rid, z.real, z.imag, w.counts_as_nest(rid), bool(w.alive[rid]), self.boots.get(rid, -1)))
            query.reply(query.key_expr, codec.encode("truth", {"tick": w.tick, "robots": rows}))
        except codec.ProtocolError as exc:
            self.counters["rejected.truth"] += 1
            query.reply_err(str(exc).encode())

    def close(self) -> None:
        for ent in (
            self.cmd_sub,
            self.alive_sub,
            self.server_sub,
            self.truth_q,
            self.token,
            self.telemetry_pub,
            *self.wake_pubs.values(),
        ):
            try:
                ent.undeclare()
            except Exception:  # already gone with the session
                pass

    # -- inbox ------------------------------------------------------------------
    def _handle(self, item, answers: dict[int, Command] | None, tick: int) -> None:
        kind, key, payload = item
        if kind == "cmd":
            payload, arrived = payload
            try:
                rid = self.keys.robot_of(key)
                fields = codec.decode("cmd", payload)
                self._check_answer(rid, fields)
            except (codec.ProtocolError, ValueError) as exc:
                reason = getattr(exc, "reason", "key")
                self.counters["rejected.cmd"] += 1
                self.counters[f"rejected.cmd.{reason}"] += 1
                self.rejections.note(reason, f"cmd on {key}: {exc}")
                return
            self.counters["cmds"] += 1
            self.heard.add((rid, fields["boot_id"]))
            self.brain_info[rid] = (fields["trips"], fields["queue_fill"], time.perf_counter())
            if fields["self_woken"]:  # paced: woken by the server's reply, not by a wake
                self.counters["cmds_self_woken"] += 1
                self._park_or_apply(fields["tick"], rid, codec.command_from(fields))
                return
            self.parked.pop(rid, None)  # a robot's answers arrive in order: this one is newer
            sent = self.woken_at.pop(rid, None)
            if sent is not None:
                self.latencies.append(arrived - sent)
                self.handled_latencies.append(time.perf_counter() - sent)
                self.latency_ticks.append(self.world.tick)
            cmd = codec.command_from(fields)
            if fields["request_tick"] >= 0 and self.clock == Clock.LOCKSTEP:  # for its tick end
                self.announced.setdefault(fields["request_tick"], set()).add(rid)
            if answers is not None and self.expect.get(rid) == fields["tick"]:
                answers[rid] = cmd
                del self.expect[rid]
            else:  # a late answer (paced, or after a stall): it applies now
                self.counters["late"] += answers is not None
                self.world.command(rid, cmd)
        elif kind == "robot-alive":
            self._token(key, payload == zenoh.SampleKind.PUT, tick)
        elif kind == "server-alive":
            self.server_up = payload == zenoh.SampleKind.PUT
            self.events.append([tick, "server-up" if self.server_up else "server-down", -1])

    def _check_answer(self, rid: int, fields: dict) -> None:
        """What a cmd must be beyond its schema: from the robot's bound process, for a
        target inside the arena, and (unless self-woken) the first answer to a wake sent."""
        if fields["robot_id"] != rid or self.boots.get(rid) != fields["boot_id"]:
            raise codec.ProtocolError(
                "impostor", f"cmd of robot {fields['robot_id']} boot {fields['boot_id']} on robot {rid}'s key"
            )
        target, half = fields["target"], self.world.half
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

    def _token(self, key: str, put: bool, tick: int) -> None:
        """A robot's liveliness token came or went. A robot id is bound to one token at a
        time: a second one is refused (counted, kept waiting) and changes nothing; only
        the bound token's going is a death (before the clock: that robot is not up yet),
        after which a waiting token is taken up as the reboot."""
        try:
            parts = key.split("/")
            rid, boot = int(parts[-2]), int(parts[-1])
        except ValueError:
            self.counters["rejected.alive"] += 1
            return
        if not 0 <= rid < self.world.n or not 0 <= boot < 2**31:
            self.counters["rejected.alive"] += 1
            return
        waiting = self.waiting.setdefault(rid, [])
        bound = self.boots.get(rid)
        if put and bound is None:
            self._bind(rid, boot, tick)
        elif put and bound != boot:
            self.counters["rejected.alive.duplicate"] += 1
            if boot not in waiting and len(waiting) < 4:  # bounded, whatever is declared
                waiting.append(boot)
        elif not put and bound == boot:
            if self.started:
                self._kill(rid, "died")
            else:  # a link lost before the clock: that robot is not up yet
                del self.boots[rid]
                self.counters["startup_drops"] += 1
            if waiting:
                self._bind(rid, waiting.pop(0), tick)
        elif not put and boot in waiting:
            waiting.remove(boot)

    def _bind(self, rid: int, boot: int, tick: int) -> None:
        if self.started and not self.world.alive[rid]:  # a body that was killed: its reboot
            self.world.revive(rid)
            self.counters["revives"] += 1
            self.events.append([tick, "revive", rid])
        self.boots[rid] = boot
        self.bound.add((rid, boot))
        self.answered.pop(rid, None)

    def _park_or_apply(self, tick: int, rid: int, cmd: Command) -> None:
        """A self-woken answer applies at its tick (the reply's due tick), not before; a
        robot has at most one waiting (a newer answer replaces it)."""
        if tick > self.world.tick:
            self.parked[rid] = (tick, cmd)
        else:
            self.parked.pop(rid, None)
            self.world.command(rid, cmd)

    def _apply_parked(self) -> None:
        for rid in sorted(r for r, (tick, _) in self.parked.items() if tick <= self.world.tick):
            self.world.command(rid, self.parked.pop(rid)[1])

    def _kill(self, rid: int, why: str) -> None:
        self.parked.pop(rid, None)
        self.boots.pop(rid, None)
        self.world.kill(rid)
        self.woken_at.pop(rid, None)
        self.counters["deaths"] += 1
        self.events.append([self.world.tick, why, rid])

    def _drain(self, answers=None, tick=-1) -> None:
        while True:
            try:
                item = self.inbox.get_nowait()
            except queue.Empty:
                return
            self._handle(item, answers, tick)

    # -- waking brains ------------------------------------------------------------
    def _wake(self, observations) -> list[int]:
        woken = []
        now = time.perf_counter()
        for rid in sorted(observations):
            if rid not in self.boots:
                continue
            self.wake_pubs[rid].put(codec.encode("wake", observations[rid], sent_tick=self.world.tick))
            self.world.wake_tick[rid] = NEVER  # until it answers
            self.expect[rid] = observations[rid].tick
            self.woken_at[rid] = now
            woken.append(rid)
        self.counters["wakes"] += len(woken)
        return woken

    def _collect(self, woken: list[int], tick: int) -> dict[int, Command]:
        answers: dict[int, Command] = {}
        deadline = time.perf_counter() + self.deadline_s
        pending = set(woken)
        while pending:
            left = deadline - time.perf_counter()
            if left <= 0:
                break
            try:
                item = self.inbox.get(timeout=left)
            except queue.Empty:
                break
            self._handle(item, answers, tick)
            pending = {r for r in pending if r not in answers and r in self.boots}
        for rid in sorted(pending):
            self.expect.pop(rid, None)
            self.world.stall(rid)
            self.world.sense[rid] = False
            self.world.wake_tick[rid] = NEVER  # not woken again until it answers
            self.counters["stalls"] += 1
            self.events.append([tick, "stall", rid])
        return answers

    # -- the server's end of tick ---------------------------------------------------
    def _end_of_tick(self, tick: int, requesters: list[int]) -> None:
        w = self.world
        payload = codec.encode(
            "tick_end",
            {
                "tick": tick,
                "time_s": tick * self.dt,
                "requests": [[rid, w.can_upload(rid), self.boots.get(rid, -1)] for rid in requesters],
            },
        )
        give_up = time.perf_counter() + self.server_wait_s
        while True:
            # longer than the server may wait for late requests (central_server.node)
            for reply in self.session.get(self.keys.tick, payload=payload, timeout=self.deadline_s + 2.0):
                if reply.ok is not None:
                    try:
                        if codec.decode("tick_done", reply.ok.payload.to_bytes())["tick"] == tick:
                            return
                    except codec.ProtocolError:
                        self.counters["rejected.tick_done"] += 1
            if time.perf_counter() > give_up:
                self.counters["server_misses"] += 1
                return
            time.sleep(0.05)  # the server is down or restarting: wait for it
            self._drain(None, tick)

    # -- telemetry ------------------------------------------------------------------
    def _telemetry(self, force: bool = False, done: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self.last_telemetry < TELEMETRY_PERIOD_S:
            return
        self.last_telemetry = now
        w = self.world
        # whole columns at once: this runs on the world's main thread ten times a second
        poses = np.round(np.column_stack([w.z.real, w.z.imag, w.heading]), 3).tolist()
        info = self.brain_info
        robots = []
        for i, ((x, y, h), st, c, a) in enumerate(zip(poses, w.states, w.carried.tolist(), w.alive.tolist())):
            trips, fill, heard = info.get(i, (0, 0, now))
            robots.append([x, y, h, st, c, a, trips, fill, round(now - heard, 2)])
        left = w.resources[w.in_arena]
        resources = np.round(np.column_stack([left.real, left.imag]), 3).tolist()
        # the live figures are of the latest answers (the record has the whole run's)
        lat = (
            np.fromiter(islice(reversed(self.latencies), LIVE_LATENCY_SAMPLES), float)
            if self.latencies
            else np.zeros(1)
        )
        counters = {
            **self.counters,
            "latency_p50_ms": round(float(np.median(lat)) * 1e3, 3),
            "latency_p99_ms": round(float(np.quantile(lat, 0.99)) * 1e3, 3),
        }
        msg = {
            "tick": w.tick,
            "tick_s": self.dt,
            "time_s": w.tick * self.dt,
            "delivered": w.delivered,
            "total": len(w.resources),
            "robots": robots,
            "resources": resources,
            "events": self.events[-50:],
            "counters": counters,
            "done": done,
            "wall_s": now - self.t0,
        }
        self.events = []
        self.telemetry_pub.put(codec.encode("telemetry", msg))
        write_json(
            self.progress_path, {"tick": w.tick, "time_s": w.tick * self.dt, "delivered": w.delivered, "done": done}
        )

    # -- the run ------------------------------------------------------------------------
    def _silent(self) -> list[int]:
        """Live robots whose bound process never answered a wake."""
        return sorted(
            rid for rid, boot in self.boots.items() if (rid, boot) not in self.heard and self.world.alive[rid]
        )

    def _p99_after(self, sim_s: float) -> float | None:
        first = round(sim_s / self.dt)
        lat = [v for v, t in zip(self.latencies, self.latency_ticks) if t >= first]
        return round(float(np.quantile(lat, 0.99)) * 1e3, 3) if lat else None

    def _worst_window_p99(self, window_s: float) -> float | None:
        """The highest p99 over consecutive ``window_s`` windows of simulated time (from
        the run's start; the last may be partial), by the tick an answer was taken up:
        whether the p99 stays low, not just on average over the run."""
        if not self.latencies:
            return None
        window = np.array(self.latency_ticks) // round(window_s / self.dt)
        lat = np.array(self.latencies)
        return round(max(float(np.quantile(lat[window == w], 0.99)) for w in np.unique(window)) * 1e3, 3)

    def _until(self, target: float, tick: int) -> None:
        """Paced: handle what arrives until the next tick is due (those answers apply at it)."""
        while True:
            left = target - time.perf_counter()
            if left <= 0:
                break
            try:
                self._handle(self.inbox.get(timeout=left), None, tick)
            except queue.Empty:
                break
        self._drain(None, tick)

    def wait_for_swarm(self) -> None:
        """Until every robot and the server are up at once. Before the clock a robot whose
        link is lost (its lease ran out: 256 processes starting on two cores can starve
        one, or the router, for seconds) is just not up, until its session reconnects.
        The progress file says how many are up, for the launcher to start more."""
        deadline = time.perf_counter() + self.startup_s
        shown = None
        while len(self.boots) < self.scenario.robots or not self.server_up:
            if shown != (len(self.boots), self.server_up):
                shown = (len(self.boots), self.server_up)
                write_json(self.progress_path, {"robots_up": shown[0], "server_up": shown[1]})
            left = deadline - time.perf_counter()
            if left <= 0:
                missing = sorted(set(range(self.scenario.robots)) - set(self.boots))
                raise TimeoutError(
                    f"only {len(self.boots)} of {self.scenario.robots} robots "
                    f"and server={'up' if self.server_up else 'down'} after "
                    f"{self.startup_s:.0f} s; missing robots: {missing[:20]}"
                )
            try:
                self._handle(self.inbox.get(timeout=left), None, 0)
            except queue.Empty:
                pass

    def run(self) -> dict[str, Any]:
        self.wait_for_swarm()
        self.started = True
        # the arena as the swarm found it, before any wake: the first telemetry's one-off
        # costs (numpy's first median alone ~10 ms of CPU) then fall before the clock,
        # not on the main thread at tick 0, the busiest tick of a paced start; its wall
        # time counts from here, the clock's from just below
        self.t0 = time.perf_counter()
        self._telemetry(force=True)
        settle_heap()
        self.t0 = time.perf_counter()
        load = MachineLoad()
        w = self.world
        observations = w.observe_all()
        lockstep = self.clock == Clock.LOCKSTEP
        while True:
            tick = w.tick
            if lockstep:
                self._drain(None, tick)  # liveliness and late answers, at the tick boundary
                woken = self._wake(observations)
                answers = self._collect(woken, tick)
                for rid in in_robot_order(answers):
                    w.command(rid, answers[rid])
                requesters = in_robot_order(self.announced.pop(tick, ()))
                if requesters and self.server_up:  # a down server: the requests are lost
                    self._end_of_tick(tick, requesters)
            else:
                lag = max(0.0, time.perf_counter() - (self.t0 + tick * self.dt / self.speed))
                self.tick_lags.append(lag)
                self.tick_lag_max = max(self.tick_lag_max, lag)
                load.tick()
                self._apply_parked()
                self._wake(observations)
            if not w.resources_conserved():
                self.counters["conservation_violations"] += 1
            self._telemetry()  # paced: while the woken brains think
            if w.done or w.tick >= self.max_ticks:
                break
            if not lockstep:
                self._until(self.t0 + (tick + 1) * self.dt / self.speed, tick)
            observations = w.step()
        wall = time.perf_counter() - self.t0
        record = build_record(
            self.scenario,
            delivery_ticks=w.tally.delivery_ticks,
            pickup_ticks=w.tally.pickup_ticks,
            distance_m=float(w.distance.sum()),
            sim_steps=w.tick,
            wall_s=wall,
            counters=dict(self.counters),
            harness=f"distributed-{self.clock}",
            oracle_s=w.oracle_s(),
        )
        lat = np.array(self.latencies) if self.latencies else np.zeros(1)
        record["counters"].update(self.links.counters)
        record["counters"].update(
            {
                "latency_p50_ms": round(float(np.median(lat)) * 1e3, 3),
                "latency_p99_ms": round(float(np.quantile(lat, 0.99)) * 1e3, 3),
                # without the first 5 simulated seconds: the time-0 decisions are one burst
                "latency_p99_after_5s_ms": self._p99_after(5.0),
                "latency_p99_worst_5s_ms": self._worst_window_p99(5.0),
                # wake to the main thread taking the answer up (its own delays included)
                "latency_handled_p99_ms": round(float(np.quantile(self.handled_latencies or [0.0], 0.99)) * 1e3, 3),
                # a bound process that never answered: a swarm that was not there (a token
                # declared by something that is not a robot, say) is no conserved run
                "silent_robots": len(self._silent()),
                "conserved": bool(w.resources_conserved()) and not self._silent(),
                "drops": w.tally.drops,
            }
        )
        # every (robot, boot) the world bound: the server's store may hold uploads of these
        # only (the launcher's audit checks)
        record["bound_boots"] = sorted([rid, boot] for rid, boot in self.bound)
        if not lockstep:  # a late tick is time the emulation fell behind real time
            lags = np.array(self.tick_lags) if self.tick_lags else np.zeros(1)
            record["counters"].update(
                {
                    "tick_lag_p99_ms": round(float(np.quantile(lags, 0.99)) * 1e3, 3),
                    "tick_lag_max_ms": round(self.tick_lag_max * 1e3, 3),
                    # and why it may have: a machine with no core to spare
                    **load.summary(),
                }
            )
        self._telemetry(force=True, done=True)
        return record
