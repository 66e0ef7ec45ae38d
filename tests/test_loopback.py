"""Both executors of the conductor give one record, fast: the in-process engine, and the
world node's own executor carrying its instructions to the real robot and server
machines over a loopback instead of Zenoh (tests/loopback.py). The node's handlers, its
inbox, the codec's payloads, the robots' replies and the server's store all run as in
a lockstep deployment; tests/test_distributed.py checks the same with real processes."""

import pytest

from experiments.engine import run_trial
from protocol.record import behaviour

from loopback import LoopbackWorld
from script_loader import script

SCENARIOS = script("behaviour_records").scenarios()


# GCFA+, and the chaos trial's crash, restart and outage (GCFA); CPFA's with the slow tests
@pytest.mark.parametrize("index", [14, 18, pytest.param(3, marks=pytest.mark.slow)])
def test_the_node_executor_gives_the_engine_s_record_on_a_committed_scenario(tmp_path, index):
    scenario = SCENARIOS[index]
    expected = behaviour(run_trial(scenario))
    node = LoopbackWorld(scenario, tmp_path / "server.db")
    try:
        got = node.run()
    finally:
        node.close()
    assert {k: got[k] for k in expected} == expected
    assert node.counters["stalls"] == node.counters["server_misses"] == 0
