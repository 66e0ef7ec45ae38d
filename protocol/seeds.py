"""One SeedSequence per trial, spawned into independent streams (docs/architecture.md).

Stream 0 places the resources, 1 drives the world (firmware), 2 the server,
and 3 + i robot i's brain. Both harnesses use these very streams. A replicate
(``world.replicate`` > 0) keeps the seed's layout and draws every other stream afresh.
"""

from __future__ import annotations

import numpy as np

from protocol.scenario import Scenario

LAYOUT, WORLD, SERVER, FIRST_ROBOT = 0, 1, 2, 3
RESPAWN = 1_000_000  # a stream of its own past every robot's (at most 1024)
HOOK = RESPAWN + 1  # the world hook's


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


def _own_child(sc: Scenario, key: int) -> np.random.Generator:
    """A child of the trial's root that no other stream is, so the others draw what they
    drew without it."""
    replicate = sc.params.world.replicate
    root = np.random.SeedSequence([sc.seed, replicate] if replicate else sc.seed)
    return np.random.default_rng(np.random.SeedSequence(root.entropy, spawn_key=(key,)))


def respawn_rng(sc: Scenario) -> np.random.Generator:
    """The stream that places resources coming back (world.respawn)."""
    return _own_child(sc, RESPAWN)


def hook_rng(sc: Scenario) -> np.random.Generator:
    """The world hook's stream (world.hook)."""
    return _own_child(sc, HOOK)


def robot_rng(sc: Scenario, robot_id: int, boot: int = 0) -> np.random.Generator:
    """Robot i's stream; a rebooted brain (boot > 0) gets a fresh child of it."""
    seq = _children(sc)[FIRST_ROBOT + robot_id]
    if boot:
        seq = seq.spawn(boot)[-1]
    return np.random.default_rng(seq)
