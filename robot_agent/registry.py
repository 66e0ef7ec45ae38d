"""The controller registry: algorithm name -> brain class.

Add a strategy of your own with ``register("mine", MyBrain)``; a brain takes
``(robot_id, scenario, rng, boot_id)`` and has ``step(observation) -> command``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from protocol.messages import Command, Observation
from protocol.scenario import Scenario, ScenarioError
from robot_agent.cpfa import CpfaBrain
from robot_agent.gcfa import GcfaBrain
from robot_agent.gcfa_plus import GcfaPlusBrain


class Brain(Protocol):
    robot_id: int

    def step(self, obs: Observation) -> Command: ...


_CONTROLLERS: dict[str, type] = {"cpfa": CpfaBrain, "gcfa": GcfaBrain, "gcfa_plus": GcfaPlusBrain}


def register(name: str, cls: type) -> None:
    _CONTROLLERS[name] = cls


def names() -> list[str]:
    return sorted(_CONTROLLERS)


def controller(name: str) -> type:
    try:
        return _CONTROLLERS[name]
    except KeyError:
        raise ScenarioError(f"algorithm: unknown {name!r}; choose from {', '.join(names())}") from None


def make_brain(scenario: Scenario, robot_id: int, rng: np.random.Generator, boot_id: int = 0) -> Brain:
    return controller(scenario.algorithm)(robot_id, scenario, rng, boot_id)
