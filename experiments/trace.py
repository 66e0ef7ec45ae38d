"""``forage sim --trace FILE``: an in-process run written in the trace format of
``forage up --trace``, so that replay, plot and series read either.

First the scenario; then every ``every_s`` simulated seconds (and at the end) the world's
telemetry and the server's grid, encoded by the codec as the nodes encode them; a frame's
time is the wall time since the run began, as a recording's is.
"""

from __future__ import annotations

import time

import msgpack

from dashboard.replay import scenario_frame
from protocol import codec
from protocol.security import open_private
from protocol.timing import FRAME_EVERY_S
from world.telemetry import Telemetry

EVERY_S = FRAME_EVERY_S  # as a lockstep deployment's world sends its telemetry


class TraceWriter:
    def __init__(self, trial, path: str, every_s: float = EVERY_S):
        self.trial = trial
        self.file = open_private(path, "wb")
        self.file.write(scenario_frame(trial.scenario))
        self.telemetry = Telemetry(trial.world)
        self.every = max(1, round(every_s / trial.dt))
        self.t0 = time.perf_counter()

    def tick(self, done: bool = False) -> None:
        """After a tick: a frame if one is due (or the run is done)."""
        if done or self.trial.world.tick % self.every == 0:
            self._write(done)

    def _write(self, done: bool) -> None:
        t, now = self.trial, time.perf_counter() - self.t0
        info = {
            i: (getattr(b, "trip", 0), getattr(b, "queue_fill", 0), now) for i, b in enumerate(t.brains)
        }  # every brain heard at once
        counters = {"wakes": t.world.tally.wakes, **t.server.counters}
        tele = self.telemetry.message([], info, counters, now, now, done)
        grid = {**t.server.observed(), "counters": dict(t.server.counters)}
        for kind, fields in (("telemetry", tele), ("grid", grid)):
            self.file.write(msgpack.packb([now, kind, codec.encode(kind, fields)]))

    def close(self) -> None:
        self.file.close()
