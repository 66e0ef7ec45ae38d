"""`forage replay TRACE`: play a recorded run (forage up --trace) in the same dashboard.

Keys: p or space pauses, + and - change the speed, g toggles the grid, q quits.
"""

from __future__ import annotations

import time

import msgpack
from rich.live import Live

from dashboard.live import Keyboard, LiveView, apply_message
from dashboard.state import DashState


def frames(path: str):
    """(seconds since the recording started, kind, payload) frames of a trace file."""
    with open(path, "rb") as f:
        for item in msgpack.Unpacker(f, raw=False, max_buffer_size=8 << 20):
            if isinstance(item, list) and len(item) == 3 and isinstance(item[1], str) and isinstance(item[2], bytes):
                yield float(item[0]), item[1], item[2]


def replay(path: str, speed: float = 1.0, console=None) -> DashState:
    state = DashState(run=path)
    view = LiveView(state, console)
    keyboard = Keyboard()
    with keyboard.active(), Live(console=view.console, screen=console is None, auto_refresh=False) as live:
        clock = 0.0  # trace time shown so far
        last = time.monotonic()
        for at, kind, payload in frames(path):
            while clock < at and not view.quit:
                keys = keyboard.pressed()
                for k in keys:
                    speed = speed * 2 if k == "+" else speed / 2 if k == "-" else speed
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
