"""One SeedSequence per trial, spawned into the streams of DESIGN.md.

Stream 0 places the resources, 1 drives the world (firmware), 2 the server,
and 3 + i robot i's brain. Both harnesses use these very streams.
"""

from __future__ import annotations

import numpy as np

LAYOUT, WORLD, SERVER, FIRST_ROBOT = 0, 1, 2, 3


def streams(seed: int, robots: int) -> list[np.random.Generator]:
    children = np.random.SeedSequence(seed).spawn(FIRST_ROBOT + robots)
    return [np.random.default_rng(c) for c in children]


def robot_rng(seed: int, robots: int, robot_id: int, boot: int = 0) -> np.random.Generator:
    """Robot i's stream; a rebooted brain (boot > 0) gets a fresh child of it."""
    seq = np.random.SeedSequence(seed).spawn(FIRST_ROBOT + robots)[FIRST_ROBOT + robot_id]
    if boot:
        seq = seq.spawn(boot)[-1]
    return np.random.default_rng(seq)
