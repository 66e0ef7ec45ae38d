"""Bounded memory: brain and server state stay under fixed bounds whatever the duration."""

import pytest

from experiments.engine import Trial
from forage_api import MEMORY_AFTER_TRIPS, MEMORY_CAP_BYTES, state_bytes
from protocol.scenario import Scenario

BRAIN_BOUND = MEMORY_CAP_BYTES  # the controller API's contract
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
                sizes.append(max(state_bytes(b) for b in t.brains))
                server.append(state_bytes(t.server))
        trips = sum(b.trip for b in t.brains)
        assert trips > MEMORY_AFTER_TRIPS, trips
        assert max(sizes) < BRAIN_BOUND, sizes
        assert max(server) < SERVER_BOUND, server
        assert max(server) < 1.5 * server[0] + 4000  # no growth with time beyond fill-up
        if alg != "cpfa":
            assert all(len(b.log) <= 20 for b in t.brains)
            assert all(b.log.pending is None or len(b.log.pending[1]) <= 20 for b in t.brains)
            assert t.server.counters["uploads.accepted"] > 100
