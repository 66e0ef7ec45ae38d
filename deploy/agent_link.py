"""What a host's agent (deploy.host_agent) tells the launcher of a host without the world:
the world's time and end as it heard them in the telemetry, how many of the host's
robots are up, and what to do once the host's router runs."""

from __future__ import annotations

from collections.abc import Callable


class AgentLink:
    def __init__(self):
        self.world_done = False  # it saw the run end
        self.heard_time: float | None = None  # the world's time it last heard
        self.count_up: Callable[[], int] | None = None  # how many of the host's robots are up
        self.on_router_up: Callable | None = None  # called with the launcher once its router runs

    def attach(self, on_router_up: Callable, count_up: Callable[[], int]) -> None:
        self.on_router_up, self.count_up = on_router_up, count_up

    def heard(self, time_s: float, done: bool) -> None:
        """The world's telemetry, as the agent heard it."""
        self.heard_time = time_s
        self.world_done = self.world_done or done
