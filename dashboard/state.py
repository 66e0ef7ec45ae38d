"""What the dashboard knows: the latest telemetry, grid snapshot and process table.

Fed by decoded messages (live subscriptions or a replayed trace); it keeps only
the newest of each plus short bounded histories, so drawing never falls behind.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Any

ROBOT_FIELDS = ("x", "y", "heading", "state", "carrying", "alive", "trips", "queue", "heard")
EVENT_LOG = 200
REPLAY_SPEED = 20.0  # forage replay: simulated seconds a wall second (the default run's 3,000 s in 2.5 min)
SCENARIO_MAX_BYTES = 64 * 1024  # a trace's scenario frame


def parse_scenario(payload: bytes):
    """A trace's scenario frame (JSON of Scenario.to_dict()), checked as the scenario is
    built; None for one that does not describe a scenario."""
    import json

    from protocol.scenario import ScenarioError, scenario_from_mapping

    if len(payload) > SCENARIO_MAX_BYTES:
        return None
    try:
        data = json.loads(payload)
        return scenario_from_mapping(data) if isinstance(data, dict) else None
    except (ValueError, TypeError, RecursionError, ScenarioError):
        return None


@dataclass
class DashState:
    run: str = ""
    telemetry: dict[str, Any] | None = None
    grid: dict[str, Any] | None = None
    procs: dict[str, Any] = field(default_factory=dict)
    events: deque = field(default_factory=lambda: deque(maxlen=EVENT_LOG))
    tenths: dict[int, float] = field(default_factory=dict)  # k -> sim time k*10 % was reached
    rates: dict[str, float] = field(default_factory=dict)
    rejected: Counter = field(default_factory=Counter)  # bad messages dropped, by kind.reason
    show_grid: bool = True
    paused: bool = False
    replay_speed: float | None = None  # a replay: simulated seconds a wall second (None: live)
    ended: bool = False  # a replay at the trace's end
    scenario: Any = None  # a trace's, when it names one
    _last: tuple[float, dict[str, int]] | None = None
    _delivered: int = 0
    _exact: int = 0  # tenths the world has told at their deliveries' ticks

    def on_telemetry(self, msg: dict[str, Any]) -> None:
        now = msg["wall_s"]  # the run's own clock: rates are right in a replay too
        total = max(1, msg["total"])
        for k in range(1, 11):
            if k not in self.tenths and msg["delivered"] >= -(-k * total // 10):
                self.tenths[k] = msg["time_s"]
        if msg["delivered"] > self._delivered:
            self.events.append((msg["time_s"], f"delivered {msg['delivered']}/{total}"))
            self._delivered = msg["delivered"]
        for tick, what, rid in msg.get("events", []):
            if what == "tenth":  # the delivery's own time, as the record has it
                self._exact += 1
                if self._exact <= 10:
                    self.tenths[self._exact] = tick * msg["tick_s"]
                    self.events.append((tick * msg["tick_s"], f"{self._exact * 10} % collected (robot {rid})"))
                continue
            who = f"robot {rid}" if rid >= 0 else "server"
            self.events.append((tick * msg["tick_s"], f"{who}: {what}"))
        counters = {k: v for k, v in msg.get("counters", {}).items() if isinstance(v, int)}
        if self._last is not None and now > self._last[0]:
            dt = now - self._last[0]
            for name in ("wakes", "cmds", "stalls", "late", "rejected.cmd"):
                self.rates[name] = (counters.get(name, 0) - self._last[1].get(name, 0)) / dt
        self._last = (now, counters)
        self.telemetry = msg

    def on_grid(self, msg: dict[str, Any]) -> None:
        old = (self.grid or {}).get("counters", {})
        for name in ("rejected",):
            if msg["counters"].get(name, 0) > old.get(name, 0):
                self.events.append((self.sim_time, f"server rejected {msg['counters'][name]} request(s) so far"))
        self.grid = msg

    def on_procs(self, msg: dict[str, Any]) -> None:
        msg = msg.get("procs", msg)
        for note in msg.get("events", []):
            self.events.append((self.sim_time, note))
        # each host reports its own robots: the table is their union
        robots = {**self.procs.get("robots", {}), **msg.get("robots", {})}
        self.procs = {**msg, "robots": robots}

    @property
    def sim_time(self) -> float:
        return self.telemetry["time_s"] if self.telemetry else 0.0

    @property
    def done(self) -> bool:
        return bool(self.telemetry and self.telemetry.get("done"))

    def robots(self) -> list[dict[str, Any]]:
        rows = (self.telemetry or {}).get("robots", [])
        return [dict(zip(ROBOT_FIELDS, r), id=i) for i, r in enumerate(rows)]
