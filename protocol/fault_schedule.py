"""The fault plan's schedule that both harnesses follow: which robots crash."""

from __future__ import annotations

import numpy as np

from protocol.scenario import Scenario


def crash_set(scenario: Scenario) -> list[int]:
    """Which robots crash: drawn from the seed alone, the same in both harnesses."""
    k = min(scenario.params.faults.crash_robots, scenario.robots)
    if k == 0:
        return []
    rng = np.random.default_rng([scenario.seed, 0xC4A5])
    return sorted(int(i) for i in rng.choice(scenario.robots, size=k, replace=False))
