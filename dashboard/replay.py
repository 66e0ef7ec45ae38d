"""`forage replay TRACE`: play a recorded run (forage up --trace) in the same dashboard.

Keys: p or space pauses, n steps a frame, ] and [ seek a minute on and back, + and - change
the speed, g toggles the grid, q quits; at the end the last frame stays until q.
"""

from __future__ import annotations

import json
import os
import sys
import time

import msgpack
from rich.live import Live

from dashboard.live import Keyboard, LiveView, apply_message
from dashboard.render import render_dashboard
from dashboard.state import REPLAY_SPEED, DashState, parse_scenario
from protocol import codec

PRINTED_HEIGHT = 40  # the lines of the one screen a replay into a pipe or file prints


class TraceError(ValueError):
    """A file that is not a trace of ``forage up --trace``, or one cut off."""


SCENARIO = "scenario"  # a trace's first frame: the run's scenario, so that a picture can name it


def scenario_frame(scenario) -> bytes:
    """The first frame of a trace (forage up --trace and forage sim --trace alike)."""
    payload = json.dumps(scenario.to_dict(), sort_keys=True, default=str).encode()
    return msgpack.packb([0.0, SCENARIO, payload])


def trace_scenario(path: str):
    """The scenario a trace names in its first frame, or None (a trace without one, or
    one whose header does not describe a scenario: the trace is still read)."""
    try:
        _, kind, payload = next(iter(frames(path)))
    except (TraceError, StopIteration):
        return None
    return parse_scenario(payload) if kind == SCENARIO else None


def frames(path: str, cut_off: list | None = None):
    """(seconds since the recording started, kind, payload) frames of a trace file. A file
    that is no trace is a TraceError before any frame; one cut off (a run killed while
    recording) gives its whole frames and, in ``cut_off``, how many bytes were left over."""
    size = os.path.getsize(path)
    with open(path, "rb") as f:
        unpacker = msgpack.Unpacker(f, raw=False, max_buffer_size=8 << 20, strict_map_key=False)
        n = 0
        try:
            for item in unpacker:
                if not (isinstance(item, list) and len(item) == 3 and isinstance(item[1], str)):
                    raise TraceError(f"{path}: not a trace of forage up --trace (item {n} is no frame)")
                if not isinstance(item[0], int | float) or not isinstance(item[2], bytes):
                    raise TraceError(f"{path}: not a trace of forage up --trace (item {n} is no frame)")
                n += 1
                yield float(item[0]), item[1], item[2]
        except (ValueError, msgpack.UnpackException) as exc:
            if isinstance(exc, TraceError):
                raise
            raise TraceError(f"{path}: not a trace of forage up --trace ({exc})") from None
        left = size - unpacker.tell()
    if n == 0:
        raise TraceError(f"{path}: no frames: not a trace of forage up --trace, or cut off before its first")
    if left and cut_off is not None:
        cut_off.append(left)


SEEK_S = 60.0  # ] and [ move this many simulated seconds


def replay(
    path: str, speed: float = REPLAY_SPEED, console=None, cut_off: list | None = None, hold_end: bool = True
) -> DashState:
    """Play a trace in the dashboard at ``speed`` simulated seconds a second (the keys:
    p pauses, n steps a frame, ] and [ seek a minute on and back, + and - change the speed,
    q quits); at its end the last frame stays until q (``hold_end``, on a terminal)."""
    next(iter(frames(path)))  # a file that is no trace: its error before the screen is taken
    state = DashState(run=path, replay_speed=speed)
    if console is None and not sys.stdout.isatty():
        return _printed(path, state, cut_off)
    view = LiveView(state, console)
    keyboard = Keyboard()
    with keyboard.active(), Live(console=view.console, screen=console is None, auto_refresh=False) as live:
        player = _Player(path, state, view, cut_off)
        while not view.quit and not player.play(keyboard, live):
            state = player.state  # seeking back: the trace again, from its start
        state = player.state
        state.ended = True
        view.draw(live, force=True)
        while hold_end and keyboard.tty and not view.quit:
            view.handle_keys(keyboard.pressed())
            time.sleep(0.05)
    return state


class _Player:
    """The trace played against a clock of simulated seconds; ``play`` returns False when
    a seek back needs the trace read again from its start (its state rebuilt silently)."""

    def __init__(self, path: str, state: DashState, view: LiveView, cut_off: list | None):
        self.path, self.state, self.view, self.cut_off = path, state, view, cut_off
        self.clock: float | None = None  # the simulated time shown
        self.skip_to = -1.0  # frames before this simulated time apply without waiting

    def play(self, keyboard, live) -> bool:
        state, view = self.state, self.view
        last, cut = time.monotonic(), []
        for _, kind, payload in frames(self.path, cut):
            t = _sim_time(kind, payload)
            while t is not None and self.clock is not None and self.clock < t and t > self.skip_to and not view.quit:
                keys = keyboard.pressed()
                view.handle_keys(keys)
                if self._seek(keys, t):
                    if self.skip_to < self.clock:  # back: again from the start
                        self._restart()
                        return False
                    break
                now = time.monotonic()
                if not state.paused:
                    self.clock += (now - last) * state.replay_speed
                last = now
                view.draw(live)
                time.sleep(0.02)
            if view.quit:
                return True
            if t is not None:
                self.clock = t if self.clock is None else max(self.clock, t)
            apply_message(state, kind, payload)
        if self.cut_off is not None:
            self.cut_off[:] = cut
        return True

    def _seek(self, keys: list[str], next_t: float) -> bool:
        """+ - change the speed; n steps to the next frame; ] [ seek. True if the clock moved."""
        state = self.state
        for k in keys:
            if k in "+-":
                state.replay_speed *= 2 if k == "+" else 0.5
                self.view.dirty = True
            elif k == "n":
                self.clock = next_t
                return True
            elif k in "][":
                self.skip_to = self.clock + (SEEK_S if k == "]" else -SEEK_S)
                if k == "]":
                    self.clock = self.skip_to
                return True
        return False

    def _restart(self) -> None:
        old = self.state
        self.state = DashState(run=old.run, replay_speed=old.replay_speed, show_grid=old.show_grid, paused=old.paused)
        self.view.state = self.state
        self.clock = max(0.0, self.skip_to)


def _sim_time(kind: str, payload: bytes) -> float | None:
    """A telemetry frame's simulated time (the others carry none, and play with it)."""
    if kind != "telemetry":
        return None
    try:
        return codec.decode("telemetry", payload)["time_s"]
    except codec.ProtocolError:
        return None


def _printed(path: str, state: DashState, cut_off: list | None) -> DashState:
    """Into a pipe or a file there is no screen to play on: the run's last state, once."""
    from rich.console import Console

    for _, kind, payload in frames(path, cut_off):
        apply_message(state, kind, payload)
    console = Console()
    console.print(render_dashboard(state, console.width, PRINTED_HEIGHT), height=PRINTED_HEIGHT)
    return state
