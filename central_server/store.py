"""The server's durable store, as an adapter handed to the core.

The core calls ``commit_all(changes)`` before it acknowledges anything, and
``load()`` once at start to rebuild its state. ``MemoryStore`` keeps nothing
beyond the process (the in-process engine); ``central_server.sqlite_store``
keeps it in a SQLite file (the distributed emulation).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

from central_server.pheromones import Waypoint


class Served(NamedTuple):
    """A robot's last served request: its nest visit's one, and the reply it got."""

    boot: int
    visit: int
    trip: int
    tick: int  # the world's tick it was served at
    earlier_tick: int  # when the robot was last served an older trip (0: never)
    digest: int  # of the request's content: only the very same request is a repeat
    waypoint: tuple[float, float] | None = None
    block: tuple[int, int] | None = None
    fields: dict = {}  # the strategy's own fields of the reply


@dataclass(frozen=True)
class Change:
    """Everything one request changed, committed atomically."""

    upload: tuple[int, int, int] | None = None  # (robot_id, boot_id, trip) of a stored batch
    visits: tuple[tuple[int, int], ...] = ()
    reservations: tuple[tuple[int, int], ...] = ()  # cells reserved, each +1
    laid: Waypoint | None = None
    served: tuple[int, Served] | None = None  # (robot_id, its served request)
    rng: str | None = None  # the server's random stream after it (JSON of its state), if stored
    strategy: str | None = None  # the strategy's own state after it (JSON of its save()), if it keeps any


@dataclass
class Snapshot:
    visits: dict[tuple[int, int], int] = field(default_factory=dict)
    reservations: dict[tuple[int, int], int] = field(default_factory=dict)
    served: dict[int, Served] = field(default_factory=dict)  # robot -> its last served request
    waypoints: list[Waypoint] = field(default_factory=list)
    rng: str | None = None  # where the random stream had got, as of the last commit
    strategy: str | None = None  # the strategy's own state, as of the last commit


class Store(Protocol):
    def load(self) -> Snapshot | None: ...

    def commit_all(self, changes: list[Change]) -> None:
        """Store every change atomically, or raise and store none."""
        ...


class MemoryStore:
    """No durability: the in-process engine's state lives as long as the trial."""

    def __init__(self) -> None:
        self.commits = 0

    def load(self) -> Snapshot | None:
        return None

    def commit_all(self, changes: list[Change]) -> None:
        self.commits += 1
