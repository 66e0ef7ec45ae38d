"""The live dashboard: a read-only Zenoh subscriber pushed into ``rich.live.Live``.

Callbacks only queue raw payloads; the drawing loop decodes what arrived,
updates the state and redraws at most ``REFRESH_HZ`` times a second, always
from the newest state (it never falls behind: it skips frames, not data).
Keys: q quits the dashboard (not the run), g toggles the grid, p pauses.
"""

from __future__ import annotations

import os
import queue
import select
import sys
import termios
import threading
import time
import tty
from contextlib import contextmanager

import msgpack
from rich.console import Console
from rich.live import Live

from dashboard.render import render_dashboard
from dashboard.state import DashState, parse_scenario
from protocol import codec
from protocol.keys import Keys
from protocol.security import open_private

REFRESH_HZ = 4


class Feed:
    """Subscriptions of one run (telemetry, grid, processes) into a queue; may record a trace."""

    def __init__(self, session, keys: Keys, trace_path: str | None = None, header: bytes = b""):
        self.session = session
        self.keys = keys
        self.inbox: queue.Queue = queue.Queue(maxsize=10_000)
        self.trace = open_private(trace_path, "wb") if trace_path else None  # its user's alone
        if self.trace is not None:
            self.trace.write(header)  # the trace's first frame: its scenario (dashboard.replay)
        self.t0 = time.monotonic()
        self.subs = [
            session.declare_subscriber(key, self._on(kind))
            for kind, key in (("telemetry", keys.telemetry), ("grid", keys.grid), ("procs", keys.procs_all))
        ]

    def _on(self, kind: str):
        def callback(sample) -> None:
            payload = sample.payload.to_bytes()
            try:
                self.inbox.put_nowait((kind, payload))
            except queue.Full:  # the drawing loop is far behind: drop, it shows the newest
                pass

        return callback

    def apply(self, state: DashState) -> int:
        """Decode what arrived into the state (and the trace); returns how many."""
        n = 0
        while True:
            try:
                kind, payload = self.inbox.get_nowait()
            except queue.Empty:
                return n
            n += 1
            if self.trace is not None:
                self.trace.write(msgpack.packb([time.monotonic() - self.t0, kind, payload]))
            apply_message(state, kind, payload)

    def record(self, kind: str, payload: bytes) -> None:
        """A frame that did not come over the network: the run's final grid, from its store."""
        if self.trace is not None:
            self.trace.write(msgpack.packb([time.monotonic() - self.t0, kind, payload]))

    def close(self) -> None:
        for sub in self.subs:
            try:
                sub.undeclare()
            except Exception:
                pass
        if self.trace is not None:
            self.trace.close()


def apply_message(state: DashState, kind: str, payload: bytes) -> bool:
    """Decode a message through the codec's full schema into the state, as a node would;
    a bad one (or one of no kind the dashboard shows) is counted and changes nothing."""
    handlers = {"telemetry": state.on_telemetry, "grid": state.on_grid, "procs": state.on_procs}
    try:
        msg = codec.decode(kind, payload) if kind in handlers else None
    except codec.ProtocolError as exc:
        state.rejected[f"{kind}.{exc.reason}"] += 1
        return False
    if msg is None and kind == "scenario":  # a trace's first frame (dashboard.replay)
        state.scenario = parse_scenario(payload)
        if state.scenario is None:
            state.rejected["scenario.malformed"] += 1
        return state.scenario is not None
    if msg is None:
        state.rejected["unknown-kind"] += 1
        return False
    handlers[kind](msg)
    return True


class Keyboard:
    """Single key presses from a terminal, without echo; nothing when stdin is not a tty."""

    def __init__(self):
        self.keys: queue.Queue = queue.Queue()
        self.tty = sys.stdin.isatty()

    @contextmanager
    def active(self):
        if not self.tty:
            yield self
            return
        fd = sys.stdin.fileno()
        old = termios.tcgetattr(fd)
        stop = threading.Event()

        def read() -> None:
            while not stop.is_set():
                ready, _, _ = select.select([fd], [], [], 0.1)
                if ready:
                    ch = os.read(fd, 1).decode(errors="ignore")
                    if ch:
                        self.keys.put(ch)

        tty.setcbreak(fd)
        reader = threading.Thread(target=read, name="keys", daemon=True)
        reader.start()
        try:
            yield self
        finally:
            stop.set()
            reader.join(timeout=0.5)
            termios.tcsetattr(fd, termios.TCSADRAIN, old)

    def pressed(self) -> list[str]:
        out = []
        while not self.keys.empty():
            out.append(self.keys.get_nowait())
        return out


class LiveView:
    """Draw a state into the terminal; handle q / g / p."""

    def __init__(self, state: DashState, console: Console | None = None):
        self.state = state
        self.console = console or Console()
        self.quit = False
        self.last_draw = 0.0
        self.dirty = False  # a change the screen must show even while paused

    def handle_keys(self, keys: list[str]) -> None:
        for k in keys:
            if k in ("q", "Q"):
                self.quit = True
            elif k in ("g", "G"):
                self.state.show_grid = not self.state.show_grid
            elif k in ("p", "P", " "):
                self.state.paused = not self.state.paused
                self.last_draw = 0.0  # drawn at once: the screen says it is paused
                self.dirty = True

    def draw(self, live: Live, force: bool = False) -> None:
        now = time.monotonic()
        if not force and not self.dirty and (self.state.paused or now - self.last_draw < 1 / REFRESH_HZ):
            return
        self.last_draw, self.dirty = now, False
        w, h = self.console.size
        live.update(render_dashboard(self.state, w, h), refresh=True)


SILENT_S = 10.0  # forage dash: no telemetry for this long from the start is a wrong run name


class NoTelemetry(RuntimeError):
    """Nothing came from the run: it is not running under that name."""


def attach(session, run: str, silent_s: float = SILENT_S, scenario=None) -> DashState:
    """`forage dash`: watch a running deployment until q or the run's end; the last state.
    NoTelemetry if the run sends nothing for ``silent_s`` from the start."""
    state = DashState(run=run, scenario=scenario)
    feed = Feed(session, Keys(run))
    view = LiveView(state)
    keyboard = Keyboard()
    start = time.monotonic()
    try:
        with keyboard.active(), Live(console=view.console, screen=True, auto_refresh=False) as live:
            while not view.quit and not state.done:
                feed.apply(state)
                if state.telemetry is None and time.monotonic() - start > silent_s:
                    raise NoTelemetry(f"no telemetry from run {run!r} in {silent_s:.0f} s: is the name right?")
                view.handle_keys(keyboard.pressed())
                view.draw(live)
                time.sleep(0.05)
    finally:
        feed.close()
    return state
