"""Key expressions: everything of one run lives under ``swarm/<run>/``.

Several runs can share one Zenoh network; nothing of one run matches another's keys.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

RUN_NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


class RunNameError(ValueError):
    """A run name that cannot be part of a key expression."""


@dataclass(frozen=True)
class Keys:
    run: str

    def __post_init__(self) -> None:
        if not RUN_NAME.match(self.run):
            raise RunNameError(f"run: {self.run!r} must be 1-64 letters, digits, '-' or '_'")

    @property
    def prefix(self) -> str:
        return f"swarm/{self.run}"

    def wake(self, robot_id: int) -> str:  # world -> robot, pub/sub
        return f"{self.prefix}/robot/{robot_id}/wake"

    def cmd(self, robot_id: int) -> str:  # robot -> world, pub/sub
        return f"{self.prefix}/robot/{robot_id}/cmd"

    @property
    def cmd_all(self) -> str:
        return f"{self.prefix}/robot/*/cmd"

    def upload(self, robot_id: int) -> str:  # robot -> server, query/reply: its own key
        return f"{self.prefix}/server/upload/{robot_id}"

    @property
    def upload_all(self) -> str:
        return f"{self.prefix}/server/upload/*"

    @property
    def tick(self) -> str:  # world -> server, query/reply (lockstep end of tick)
        return f"{self.prefix}/server/tick"

    @property
    def grid(self) -> str:  # server -> observers, pub/sub
        return f"{self.prefix}/server/grid"

    @property
    def truth(self) -> str:  # server -> world, query/reply (ground truth)
        return f"{self.prefix}/world/truth"

    @property
    def telemetry(self) -> str:  # world -> observers, pub/sub
        return f"{self.prefix}/world/telemetry"

    def procs(self, host: str) -> str:  # a host's launcher -> observers, pub/sub
        return f"{self.prefix}/launcher/procs/{host}"

    @property
    def procs_all(self) -> str:
        return f"{self.prefix}/launcher/procs/*"

    def host_of(self, key: str) -> str:
        """The host a process table's key names."""
        return str(key).rsplit("/", 1)[1]

    def alive_robot(self, robot_id: int, boot_id: int) -> str:  # liveliness token
        return f"{self.prefix}/alive/robot/{robot_id}/{boot_id}"

    @property
    def alive_robots(self) -> str:
        return f"{self.prefix}/alive/robot/*/*"

    @property
    def alive_world(self) -> str:
        return f"{self.prefix}/alive/world"

    @property
    def alive_server(self) -> str:
        return f"{self.prefix}/alive/server"

    def robot_of(self, key: str) -> int:
        """The robot id in a robot key or liveliness key (ValueError when there is none)."""
        parts = str(key).split("/")
        return int(parts[parts.index("robot") + 1])

    def uploader_of(self, key: str) -> int:
        """The robot id an upload key is for (ValueError when there is none)."""
        return int(str(key).rsplit("/", 1)[1])
