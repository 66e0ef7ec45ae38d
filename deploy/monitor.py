"""What `forage up` shows while it runs: the dashboard, or progress lines.

The monitor is one more Zenoh client of the run: it reads the world's
telemetry and the server's grid, publishes the launcher's process table
(PIDs, memory) for any dashboard, and can record a trace for replay.
"""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager

from rich.live import Live

from dashboard.live import Feed, Keyboard, LiveView
from dashboard.replay import scenario_frame
from dashboard.state import DashState
from deploy.launcher import Launcher
from deploy.store_audit import stored_grid
from protocol import codec
from protocol.keys import Keys
from protocol.security import LAUNCHER
from protocol.timing import PROCS_PERIOD_S

FINAL_WAIT_S = 2.0  # for the world's last telemetry, sent as it exits


class Monitor:
    def __init__(self, launcher: Launcher, dash: bool, trace: str | None, quiet: bool):
        self.launcher = launcher
        self.dash = dash
        self.trace = trace
        self.quiet = quiet
        self.state = DashState(run=launcher.run, scenario=launcher.scenario)
        self.view = LiveView(self.state) if dash else None
        self.keyboard = Keyboard()
        self.session = self.feed = self.procs_pub = self.live = None
        self.last_procs = self.last_line = 0.0
        self.events_seen = 0

    @contextmanager
    def screen(self):
        if not self.dash:
            yield self
            return
        with self.keyboard.active(), Live(console=self.view.console, screen=True, auto_refresh=False) as live:
            self.live = live
            try:
                yield self
            finally:
                self.live = None

    def __call__(self, launcher: Launcher) -> None:
        if self.session is None:
            self._attach()
        self.feed.apply(self.state)
        now = time.monotonic()
        if now - self.last_procs >= PROCS_PERIOD_S:
            self._publish_procs()
            self.last_procs = now
        if self.live is not None:
            self.view.handle_keys(self.keyboard.pressed())
            if self.view.quit:  # q: the dashboard closes, the run goes on
                self.live.stop()
                self.live = None
            else:
                self.view.draw(self.live)
        elif not self.quiet and now - self.last_line >= 2.0 and self.state.telemetry:
            self.last_line = now
            t = self.state.telemetry
            alive = sum(1 for r in self.state.robots() if r["alive"])
            print(
                f"t = {t['time_s']:7.0f} s  delivered {t['delivered']:3d}/{t['total']}  "
                f"robots alive {alive}/{len(t['robots'])}  "
                f"{t['time_s'] / max(t['wall_s'], 1e-9):6.0f}x real time",
                file=sys.stderr,
            )

    def _attach(self) -> None:
        import zenoh

        from protocol.session import config

        self.session = zenoh.open(
            config("client", connect=[self.launcher.endpoint], auth=self.launcher.own_credentials(LAUNCHER))
        )
        keys = Keys(self.launcher.run)
        self.feed = Feed(self.session, keys, self.trace, header=scenario_frame(self.launcher.scenario))
        self.procs_pub = self.session.declare_publisher(keys.procs(self.launcher.host_name))

    def _publish_procs(self) -> None:
        mib = 1024 * 1024
        mem = self.launcher.rss
        robots = {}
        for rid, child in self.launcher.robots.items():
            rss = mem.get(child.name, 0) / mib
            robots[str(rid)] = [child.pid, round(rss, 1)]
        events = [what for _, what in self.launcher.events[self.events_seen :]]
        self.events_seen = len(self.launcher.events)
        self.procs_pub.put(codec.encode("procs", {"procs": {"robots": robots, "events": events}}))

    def finish(self, record: dict, wait: bool = True) -> None:
        """The run is over: the world's last telemetry (on its way still, unless the run
        was interrupted), then the grid as the store holds it, so that a trace always
        ends with the run's final state."""
        if self.feed is None:
            return
        deadline = time.monotonic() + (FINAL_WAIT_S if wait else 0.0)
        while not self.state.done and time.monotonic() < deadline:
            if not self.feed.apply(self.state):
                time.sleep(0.02)
        counters = record.get("server", {}).get("counters", {})
        grid = stored_grid(self.launcher.dir / "server.sqlite", self.launcher.scenario, counters)
        if grid is not None:
            self.feed.record("grid", codec.encode("grid", grid))

    def close(self) -> None:
        if self.feed is not None:
            self.feed.close()
        if self.session is not None:
            self.session.close()
