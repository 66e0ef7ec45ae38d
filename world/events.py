"""What the world node's shell hands its machine: an answer, or a liveliness token that
came or went."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CmdArrived:
    """A robot's answer on ``key``, received at ``arrived`` (perf_counter seconds)."""

    key: str
    payload: bytes
    arrived: float


@dataclass(frozen=True)
class RobotToken:
    """A robot's liveliness token (``.../alive/robot/<id>/<boot>``) came or went."""

    key: str
    present: bool


@dataclass(frozen=True)
class ServerToken:
    present: bool


Event = CmdArrived | RobotToken | ServerToken
