"""Bounded memory: brain and server state stay under fixed bounds whatever the duration."""

import sys

import numpy as np
import pytest

from experiments.engine import Trial
from protocol.scenario import Params, Scenario

SHARED = (Scenario, Params, np.random.Generator)  # configuration and generators, not state


def deep_size(obj, seen=None) -> int:
    seen = set() if seen is None else seen
    if id(obj) in seen or isinstance(obj, SHARED) or isinstance(obj, type):
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return obj.nbytes + sys.getsizeof(obj)
    size = sys.getsizeof(obj)
    if isinstance(obj, dict):
        size += sum(deep_size(k, seen) + deep_size(v, seen) for k, v in obj.items())
    elif isinstance(obj, (list, tuple, set, frozenset)):
        size += sum(deep_size(x, seen) for x in obj)
    elif hasattr(obj, "__dict__"):
        size += deep_size(vars(obj), seen)
    elif hasattr(obj, "__slots__"):
        size += sum(deep_size(getattr(obj, s), seen) for s in obj.__slots__ if hasattr(obj, s))
    if hasattr(obj, "_items"):
        size += sum(deep_size(x, seen) for x in obj._items)
    return size


BRAIN_BOUND = 12_000  # bytes: O(1) fields + at most 20 queued + 20 pending positions + 9 cells
SERVER_BOUND = 32_000  # bytes, 8 m arena: two 8 x 8 grids, 16 robots' keys, <= 64 waypoints


@pytest.mark.slow
def test_brain_and_server_state_stay_bounded_in_long_trials():
    # many resources keep the swarm foraging for the whole 4,000 s: hundreds of trips
    for alg in ("gcfa", "cpfa", "gcfa_plus"):
        t = Trial(
            Scenario(
                algorithm=alg,
                arena_m=8.0,
                resources=400,
                seed=1,
                time_limit_s=4000.0,
                overrides=(("cpfa.lay_pheromone_rate", 1.0),),
            )
        )
        sizes, server = [], []
        while not t.finished:
            t.tick()
            if t.world.tick % 8000 == 0:
                sizes.append(max(deep_size(b) for b in t.brains))
                server.append(deep_size(t.server))
        trips = sum(b.trip for b in t.brains)
        assert trips > 150, trips
        assert max(sizes) < BRAIN_BOUND, sizes
        assert max(server) < SERVER_BOUND, server
        assert max(server) < 1.5 * server[0] + 4000  # no growth with time beyond fill-up
        if alg != "cpfa":
            assert all(len(b.queue) <= 20 for b in t.brains)
            assert all(b.pending is None or len(b.pending[1]) <= 20 for b in t.brains)
            assert t.server.counters["uploads.accepted"] > 100
