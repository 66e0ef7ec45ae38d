"""`forage replay TRACE`: play a recorded run (forage up --trace) in the same dashboard.

Keys: p or space pauses, + and - change the speed, g toggles the grid, q quits.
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
from dashboard.state import DashState, parse_scenario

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


def replay(path: str, speed: float = 1.0, console=None, cut_off: list | None = None) -> DashState:
    next(iter(frames(path)))  # a file that is no trace: its error before the screen is taken
    state = DashState(run=path, replay_speed=speed)
    if console is None and not sys.stdout.isatty():
        return _printed(path, state, cut_off)
    view = LiveView(state, console)
    keyboard = Keyboard()
    with keyboard.active(), Live(console=view.console, screen=console is None, auto_refresh=False) as live:
        clock = 0.0  # trace time shown so far
        last = time.monotonic()
        for at, kind, payload in frames(path, cut_off):
            while clock < at and not view.quit:
                keys = keyboard.pressed()
                for k in keys:
                    speed = speed * 2 if k == "+" else speed / 2 if k == "-" else speed
                    if k in "+-":
                        state.replay_speed, view.dirty = speed, True
                view.handle_keys(keys)
                now = time.monotonic()
                if not state.paused:
                    clock += (now - last) * speed
                last = now
                view.draw(live)
                time.sleep(0.02)
            if view.quit:
                break
            apply_message(state, kind, payload)
        view.draw(live, force=True)
    return state


def _printed(path: str, state: DashState, cut_off: list | None) -> DashState:
    """Into a pipe or a file there is no screen to play on: the run's last state, once."""
    from rich.console import Console

    for _, kind, payload in frames(path, cut_off):
        apply_message(state, kind, payload)
    console = Console()
    console.print(render_dashboard(state, console.width, PRINTED_HEIGHT), height=PRINTED_HEIGHT)
    return state
