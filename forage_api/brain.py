"""What a controller is: built from a ``Setup``, it meets ``Brain``."""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from protocol.messages import Command, Observation
from protocol.scenario import Scenario

NEVER = 2**62  # a wake tick that never comes: wake me only on an event


class Setup(NamedTuple):
    """What a controller is built from (its one constructor argument)."""

    robot_id: int  # 0 .. scenario.robots - 1
    boot_id: int  # 0 at the start, one more at each restart: the same in every harness
    scenario: Scenario  # the arena, the swarm and every parameter (read-only)
    rng: np.random.Generator  # the brain's own seeded stream: every random choice draws from it
    params: Any  # the plugin's PARAMS as a named tuple of their values (empty for the built-ins)


@runtime_checkable
class Brain(Protocol):
    """A controller: the robot process holds one, and so does the in-process engine.

    ``trip`` and ``queue_fill`` are read after every step for telemetry (the dashboard's
    trips and queue columns); ``step`` is all the decision there is.
    """

    robot_id: int  # setup.robot_id
    trip: int  # nest visits so far: the trip number of its newest server request (0: none yet)

    @property
    def queue_fill(self) -> int:
        """Positions it holds for upload (0 if it keeps none)."""
        ...

    def step(self, obs: Observation) -> Command:
        """The answer to one wake: a set-point, the next wake tick and maybe a request."""
        ...
