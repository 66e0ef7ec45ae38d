"""The world node: the world's state machine (``world.machine``) carried over Zenoh.

The process owns the clock, ground truth and the bodies; it wakes each brain
with an observation (``robot/<id>/wake``) and applies the set-points it answers
with (``robot/<id>/cmd``). In ``lockstep`` each tick waits for every brain it
woke (a silent one is stalled and its body coasts to a stop) and, when requests
were made, for the server's end of tick; in ``paced`` the clock runs at K x
real time and late answers apply on the next tick. This shell holds the
session, the inbox and the clock; the machine decides; the lockstep tick is the
conductor's, carried out by ``world.lockstep``. Zenoh callbacks only
queue what they receive: the machine is touched by the main thread alone,
except for the read-only ground-truth queryable.
"""

from __future__ import annotations

import logging
import queue
import time
from collections import deque
from collections.abc import Iterable
from typing import Any

import numpy as np
import zenoh

from protocol import codec
from protocol.actions import Publish
from protocol.conductor import Conductor
from protocol.keys import Keys
from protocol.messages import Command
from protocol.process import MachineLoad, settle_heap
from protocol.record import write_json
from protocol.scenario import Scenario
from protocol.session import congestion, counting_memory_errors, direct, undeclare
from protocol.timing import (
    FRAME_EVERY_S,
    LOCKSTEP_DEADLINE_S,
    SERVER_WAIT_S,
    SLOW_FRAME_S,
    TELEMETRY_PERIOD_S,
    WORLD_STARTUP_S,
    Clock,
)
from world.events import CmdArrived, RobotToken, ServerToken
from world.latency import LATENCY_SAMPLES
from world.lockstep import LockstepExecutor
from world.machine import WorldMachine

log = logging.getLogger("world")


class WorldNode(LockstepExecutor):
    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        scenario: Scenario,
        clock: Clock,
        speed: float = 1.0,
        deadline_s: float = LOCKSTEP_DEADLINE_S,
        startup_s: float = WORLD_STARTUP_S,
        server_wait_s: float = SERVER_WAIT_S,
        progress_path: str | None = None,
        controller: dict[str, Any] | None = None,
        frames_by_sim_time: bool = False,
    ):
        self.session = session
        self.keys = keys
        self.scenario = scenario
        self.clock = Clock(clock)
        self.speed = speed
        self.deadline_s = deadline_s
        self.startup_s = startup_s
        self.server_wait_s = server_wait_s
        self.progress_path = progress_path
        self.machine = WorldMachine(scenario, keys, self.clock, controller)
        self.dt = self.machine.dt
        self.inbox: queue.Queue = queue.Queue()
        # paced: how late each tick's wakes went out against the clock's schedule (the
        # latest ticks', and the whole run's worst)
        self.tick_lags: deque[float] = deque(maxlen=LATENCY_SAMPLES)
        self.tick_lag_max = 0.0
        self.last_telemetry, self.last_frame_tick, self.last_progress = 0.0, -1, 0.0
        self.frame_ticks = max(1, round(FRAME_EVERY_S / self.dt))
        self.frames_by_sim_time = frames_by_sim_time and self.clock == Clock.LOCKSTEP
        self.t0 = time.perf_counter()
        self._declare()

    @property
    def world(self):
        return self.machine.world

    @property
    def counters(self):
        return self.machine.counters

    # -- zenoh ----------------------------------------------------------------
    def _declare(self) -> None:
        s, k = self.session, self.keys
        self.token = s.liveliness().declare_token(k.alive_world)
        # express: a wake or an answer goes out at once, not batched with what follows it
        cc = congestion(self.clock)
        self.pubs = {
            k.wake(i): s.declare_publisher(k.wake(i), express=True, congestion_control=cc)
            for i in range(self.scenario.robots)
        }
        self.pubs[k.telemetry] = s.declare_publisher(k.telemetry)
        # an answer's latency ends when it reaches this process, not when the main thread
        # (perhaps busy stepping the world) takes it up: within the tick that makes no odds
        self.cmd_sub = s.declare_subscriber(
            k.cmd_all,
            direct(
                counting_memory_errors(
                    self.counters,
                    lambda sample: self.inbox.put(
                        CmdArrived(str(sample.key_expr), sample.payload.to_bytes(), time.perf_counter())
                    ),
                )
            ),
        )
        self.alive_sub = s.liveliness().declare_subscriber(
            k.alive_robots,
            lambda sample: self.inbox.put(RobotToken(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)),
            history=True,
        )
        self.server_sub = s.liveliness().declare_subscriber(
            k.alive_server,
            lambda sample: self.inbox.put(ServerToken(sample.kind == zenoh.SampleKind.PUT)),
            history=True,
        )
        self.truth_q = s.declare_queryable(k.truth, direct(counting_memory_errors(self.counters, self._answer_truth)))

    def _answer_truth(self, query: zenoh.Query) -> None:
        """Ground truth for the server, at any time (also while the main loop waits)."""
        try:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            query.reply(query.key_expr, self.machine.truth(payload))
        except codec.ProtocolError as exc:
            query.reply_err(str(exc).encode())

    def _put(self, actions: Iterable[Publish]) -> None:
        for action in actions:
            self.pubs[action.key].put(action.payload)

    def close(self) -> None:
        undeclare(self.cmd_sub, self.alive_sub, self.server_sub, self.truth_q, self.token, *self.pubs.values())

    # -- inbox ------------------------------------------------------------------
    def _take(self, timeout: float | None, answers: dict[int, Command] | None = None) -> bool:
        """Hand the machine the next event (waiting up to ``timeout``); False if none came."""
        try:
            event = self.inbox.get(timeout=timeout) if timeout is not None else self.inbox.get_nowait()
        except queue.Empty:
            return False
        self.machine.handle(event, time.perf_counter(), answers)
        return True

    def _drain(self) -> None:
        while self._take(None):
            pass

    def _until(self, target: float) -> None:
        """Paced: handle what arrives until the next tick is due (those answers apply at it)."""
        while True:
            left = target - time.perf_counter()
            if left <= 0 or not self._take(left):
                break
        self._drain()

    # -- telemetry ------------------------------------------------------------------
    def _telemetry(self, force: bool = False, done: bool = False) -> None:
        now = time.perf_counter()
        if not force and not self._telemetry_due(now):
            return
        self.last_telemetry, self.last_frame_tick = now, self.world.tick
        self._put([self.machine.telemetry(now, now - self.t0, done)])
        # the progress file at the wall rate (a file a frame of a fast lockstep run would
        # cost the world's core more than its telemetry does), and whenever it is forced
        if force or done or now - self.last_progress >= TELEMETRY_PERIOD_S:
            self.last_progress = now
            write_json(self.progress_path, self.machine.progress(done))

    def _telemetry_due(self, now: float) -> bool:
        """At most TELEMETRY_PERIOD_S apart; or, in lockstep with a trace recorded
        (``frames_by_sim_time``), each FRAME_EVERY_S of simulated time, as forage sim
        --trace writes its frames (and at least every SLOW_FRAME_S of wall time: a slow
        run's dashboard still moves). A frame each simulated second costs a fast run's
        world a quarter more CPU a message: only a trace asks for it."""
        if not self.frames_by_sim_time:
            return now - self.last_telemetry >= TELEMETRY_PERIOD_S
        tick = self.world.tick
        if tick % self.frame_ticks == 0 and tick != self.last_frame_tick:
            return True
        return now - self.last_telemetry >= SLOW_FRAME_S

    # -- the run ------------------------------------------------------------------------
    def wait_for_swarm(self) -> None:
        """Until every robot and the server are up at once. Before the clock a robot whose
        link is lost (its lease ran out: 256 processes starting on two cores can starve
        one, or the router, for seconds) is just not up, until its session reconnects.
        The progress file says how many are up, for the launcher to start more."""
        m = self.machine
        deadline = time.perf_counter() + self.startup_s
        shown = None
        while not m.swarm_up:
            if shown != (len(m.boots), m.server_up):
                shown = (len(m.boots), m.server_up)
                write_json(self.progress_path, {"robots_up": shown[0], "server_up": shown[1]})
            left = deadline - time.perf_counter()
            if left <= 0:
                raise TimeoutError(
                    f"only {len(m.boots)} of {self.scenario.robots} robots "
                    f"and server={'up' if m.server_up else 'down'} after "
                    f"{self.startup_s:.0f} s; missing robots: {m.missing()[:20]}"
                )
            self._take(left)

    def _paced_tick(self, observations, load: MachineLoad) -> None:
        lag = max(0.0, time.perf_counter() - self._due(self.world.tick))
        self.tick_lags.append(lag)
        self.tick_lag_max = max(self.tick_lag_max, lag)
        load.tick()
        self.machine.apply_parked()
        self._publish_wakes(observations)

    def _publish_wakes(self, observations) -> set[int]:
        wakes = self.machine.wake(observations, time.perf_counter())
        self._put(wakes.values())
        return set(wakes)

    def _due(self, tick: int) -> float:
        """When the paced clock's ``tick`` is due."""
        return self.t0 + tick * self.dt / self.speed

    def run(self) -> dict[str, Any]:
        self.wait_for_swarm()
        observations = self.machine.start()
        # the arena as the swarm found it, before any wake: the first telemetry's one-off
        # costs (numpy's first median alone ~10 ms of CPU) then fall before the clock,
        # not on the main thread at tick 0, the busiest tick of a paced start; its wall
        # time counts from here, the clock's from just below
        self.t0 = time.perf_counter()
        self._telemetry(force=True)
        settle_heap()
        self.t0 = time.perf_counter()
        load = MachineLoad()
        lockstep = self.clock == Clock.LOCKSTEP
        try:
            self._loop(observations, load)
            interrupted = False
        except SystemExit:  # SIGTERM once the clock runs (Ctrl-C in forage up): a record of so far
            interrupted = True
        record = self.machine.record(time.perf_counter() - self.t0, None if lockstep else self._paced_figures(load))
        if interrupted:
            record["interrupted"] = True
            return record
        self._telemetry(force=True, done=True)
        return record

    def _loop(self, observations, load: MachineLoad) -> None:
        if self.clock == Clock.LOCKSTEP:
            self._lockstep(observations)
            return
        conductor = Conductor(self.scenario)  # paced: its end and failure rules, on the wall clock's timing
        while True:
            tick = self.world.tick
            self._paced_tick(observations, load)
            self.machine.check_conservation()
            self._telemetry()  # while the woken brains think
            conductor.fail(self.machine.take_failed())
            if conductor.ends(tick, self.world.done):
                return
            self._until(self._due(tick + 1))
            self.machine.rewake_overdue(time.perf_counter())
            observations = self.world.step()

    def _paced_figures(self, load: MachineLoad) -> dict[str, Any]:
        """A late tick is time the emulation fell behind real time; and why it may have:
        a machine with no core to spare."""
        lags = np.array(self.tick_lags) if self.tick_lags else np.zeros(1)
        return {
            "tick_lag_p99_ms": round(float(np.quantile(lags, 0.99)) * 1e3, 3),
            "tick_lag_max_ms": round(self.tick_lag_max * 1e3, 3),
            **load.summary(),
        }
