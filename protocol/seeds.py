"""One SeedSequence per trial, spawned into independent streams (docs/architecture.md).

Stream 0 places the resources, 1 drives the world (firmware), 2 the server,
and 3 + i robot i's brain. Both harnesses use these very streams. A replicate
(``world.replicate`` > 0) keeps the seed's layout and draws every other stream afresh.
"""

from __future__ import annotations

import numpy as np

from protocol.scenario import Scenario

LAYOUT, WORLD, SERVER, FIRST_ROBOT = 0, 1, 2, 3


def _children(sc: Scenario) -> list[np.random.SeedSequence]:
    children = np.random.SeedSequence(sc.seed).spawn(FIRST_ROBOT + sc.robots)
    replicate = sc.params.world.replicate
    if replicate:
        layout = children[LAYOUT]
        children = np.random.SeedSequence([sc.seed, replicate]).spawn(FIRST_ROBOT + sc.robots)
        children[LAYOUT] = layout
    return children


def streams(sc: Scenario) -> list[np.random.Generator]:
    return [np.random.default_rng(c) for c in _children(sc)]


def robot_rng(sc: Scenario, robot_id: int, boot: int = 0) -> np.random.Generator:
    """Robot i's stream; a rebooted brain (boot > 0) gets a fresh child of it."""
    seq = _children(sc)[FIRST_ROBOT + robot_id]
    if boot:
        seq = seq.spawn(boot)[-1]
    return np.random.default_rng(seq)
