"""The clock modes and every timing the processes agree on, in one place.

Wall-clock seconds unless a name says otherwise; the simulated tick is the
scenario's ``world.tick_s``.
"""

from __future__ import annotations

from enum import StrEnum


class Clock(StrEnum):
    """How the world's clock runs in a distributed run (docs/architecture.md, time)."""

    LOCKSTEP = "lockstep"  # each tick waits for every woken brain: the in-process record
    PACED = "paced"  # K x real time: latency and loss matter


CLOCKS = tuple(c.value for c in Clock)

LEASE_MS = 1000  # Zenoh's link lease: with 1 s a frozen peer is seen dead in ~0.75 s
LOCKSTEP_DEADLINE_S = 2.0  # how long a lockstep tick waits for a woken brain
REWAKE_S = 5.0  # a brain woken this long ago and still unheard is woken again
SERVER_TIMEOUT_S = 2.0  # how long a robot waits for the server's reply
WORLD_GRACE_S = 15.0  # robots and the server outlive a vanished world this long (a partition)
WORLD_STARTUP_S = 60.0  # how long the world waits for the swarm to come up
ROBOT_STARTUP_S = 30.0  # how long a robot waits for the server's queryable
ROUTE_POLL_S = 0.02  # how often a starting node looks whether its routes exist yet
SERVER_WAIT_S = 10.0  # lockstep: how long the world retries its end of tick on a down server
TRUTH_TIMEOUT_S = 1.0  # the server's ground-truth query to the world
REQUEST_WAIT_S = 1.0  # lockstep: how long announced requests may lag the world's end of tick
PENDING_MAX_AGE_S = 30.0  # a request the world never announces is refused after this
TELEMETRY_PERIOD_S = 0.1  # the world's telemetry, at most 10 a second (paced)
# lockstep: the world's telemetry each simulated second, as forage sim --trace writes its
# frames, so a trace of either draws the same; and at least this often in wall time
FRAME_EVERY_S = 1.0
SLOW_FRAME_S = 1.0
GRID_PERIOD_S = 0.5  # the server's grid snapshots, at most 2 a second
PROCS_PERIOD_S = 1.0  # the launcher's process table, once a second
