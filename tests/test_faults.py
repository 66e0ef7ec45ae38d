"""Faults: the seeded link layer in both harnesses, crashes, outages, and the invariants."""

import pytest

from deploy.launcher import Launcher
from deploy.run import run_deployment
from experiments.engine import Trial, run_trial
from protocol.exchange import FaultSchedule, crash_set
from protocol.links import LinkLayer
from protocol.record import behaviour
from protocol.scenario import FaultParams, Scenario, ScenarioError, load_fault_plan

LINKS = {
    "faults.uploads_loss": 0.2,
    "faults.uploads_latency_s": 0.5,
    "faults.assignments_loss": 0.2,
    "faults.assignments_jitter_s": 1.0,
    "faults.observations_loss": 0.1,
    "faults.observations_latency_s": 0.25,
    "faults.commands_loss": 0.05,
    "faults.commands_jitter_s": 0.5,
}


def test_link_layer_is_seeded_and_per_robot():
    f = FaultParams(uploads_loss=0.5, uploads_jitter_s=1.0)
    a = LinkLayer(f, 7, 4, 1 / 16)
    b = LinkLayer(f, 7, 4, 1 / 16)
    seq_a = [a.decide("uploads", i % 4) for i in range(400)]
    assert seq_a == [b.decide("uploads", i % 4) for i in range(400)]
    lost = sum(d is None for d in seq_a)
    assert 150 < lost < 250
    assert all(d is None or 0 <= d <= 16 for d in seq_a)
    assert not LinkLayer(FaultParams(), 7, 4, 1 / 16).active("uploads")


def test_a_restarted_process_draws_a_link_stream_of_its_own_the_same_in_every_harness():
    f = FaultParams(uploads_loss=0.5)
    fresh, restarted, again = (LinkLayer(f, 7, 4, 1 / 16) for _ in range(3))
    restarted.restart("uploads", 2, 1)
    again.restart("uploads", 2, 1)
    draws = [[layer.decide("uploads", 2) for _ in range(64)] for layer in (fresh, restarted, again)]
    assert draws[1] == draws[2] != draws[0]


def test_no_faults_is_the_fault_free_record():
    sc = Scenario(robots=6, arena_m=7.0, resources=8, seed=3)
    zero = sc.with_overrides(**{"faults.uploads_loss": 0.0})
    assert behaviour(run_trial(sc)) | {"overrides": {}, "scenario_hash": ""} == behaviour(run_trial(zero)) | {
        "overrides": {},
        "scenario_hash": "",
    }


@pytest.mark.slow
def test_inprocess_faults_keep_every_invariant():
    # to 800 s, 300 s after the last fault: the faults' every effect, not the endgame
    sc = Scenario(robots=8, arena_m=8.0, resources=12, seed=2, time_limit_s=800.0).with_overrides(
        **LINKS,
        **{
            "faults.crash_robots": 2,
            "faults.crash_at_s": 150.0,
            "faults.crash_restart_s": 60.0,
            "faults.server_down_at_s": 300.0,
            "faults.server_down_s": 200.0,
        },
    )
    t = Trial(sc)
    while not t.finished:
        t.tick()
        assert t.world.resources_conserved()
    record = t.record(0.0)
    assert record["sim_time_s"] == sc.time_limit_s
    assert [s for s in record["collection_times_s"] if s > 500.0]  # deliveries after the server's return
    assert t.server.audit()
    c = record["counters"]
    assert c["crashes"] == 2 and c["restarts"] == 2 and c["uploads.lost"] > 0
    assert crash_set(sc) == crash_set(sc) and len(crash_set(sc)) == 2


@pytest.mark.distributed
def test_lockstep_with_link_faults_matches_the_engine_bit_for_bit():
    sc = Scenario(robots=4, arena_m=6.0, resources=6, seed=1, time_limit_s=400.0).with_overrides(**LINKS)
    record = run_deployment(Launcher(sc, deadline_s=30.0))  # equality, not the deadline, is tested
    expected = behaviour(run_trial(sc))
    assert {k: record[k] for k in expected} == expected
    assert record["counters"]["observations.lost"] > 0


CRASHES = {"faults.crash_robots": 2, "faults.crash_at_s": 100.0, "faults.crash_restart_s": 50.0}


@pytest.mark.distributed
def test_lockstep_crashes_and_restarts_land_on_their_ticks_and_match_the_engine():
    """The lockstep world waits at the crash and the restart tick for the processes to go
    and come back: the deaths and returns fall on the plan's ticks, as in process."""
    sc = Scenario(robots=6, arena_m=8.0, resources=12, seed=3, time_limit_s=600.0).with_overrides(**CRASHES)
    record = run_deployment(Launcher(sc))
    expected = behaviour(run_trial(sc))
    assert {k: record[k] for k in expected} == expected
    s = FaultSchedule.of(sc)
    assert sorted(record["lives"]) == sorted(
        [[s.crash_tick, "died", r] for r in s.crashed] + [[s.restart_tick, "revive", r] for r in s.crashed]
    )
    assert "fault_hold_timeouts" not in record["counters"]


def test_fault_plan_files(tmp_path, root):
    sc = load_fault_plan(root / "deploy" / "faults" / "chaos.toml", Scenario())
    assert sc.params.faults.uploads_loss == 0.2 and sc.params.faults.crash_robots == 1
    bad = tmp_path / "bad.toml"
    bad.write_text("[faults]\nuploads_loss = 2.0\n")
    with pytest.raises(ScenarioError, match="faults.uploads_loss"):
        load_fault_plan(bad, Scenario())


@pytest.mark.distributed
def test_chaos_upload_loss_a_crash_and_a_server_restart_keep_every_invariant(root):
    """The CI chaos test: a small distributed run through the chaos plan."""
    sc = load_fault_plan(
        root / "deploy" / "faults" / "chaos.toml",
        Scenario(robots=6, arena_m=7.0, resources=12, seed=4, time_limit_s=800.0),
    )
    launcher = Launcher(sc)
    record = run_deployment(launcher)
    # the lockstep world holds its clock for each fault, and a restarted process draws its
    # link decisions as in process: the run is the in-process one
    expected = behaviour(run_trial(sc))
    assert {k: record[k] for k in expected} == expected
    seen = {k: record[k] for k in ("censored", "sim_time_s", "counters", "faults", "processes", "collection_times_s")}
    assert record["collected"] == 12 or record["sim_time_s"] == sc.time_limit_s, seen
    assert [t for t in record["collection_times_s"] if t > 300.0], seen  # deliveries after the server came back
    assert record["server"]["counters"]["requests"] > 0, seen  # the restarted server served the swarm
    c, p, server = record["counters"], record["processes"], record["server"]
    assert c["conserved"] and c.get("conservation_violations", 0) == 0
    assert c["deaths"] >= 1 and c.get("revives", 0) >= 1, (c, record["faults"])
    assert p["robot_restarts"] == 1 and p["server_restarts"] == 1
    assert p["orphans"] == 0 and p["memory_errors"] == []
    assert server["audit"] and "internal_errors" not in server["counters"]
    assert record["robot_counters"]["acked_visits"] <= server["stored"][0]
    assert record["robot_counters"]["uploads.lost"] > 0
    crashed = crash_set(sc)
    s = FaultSchedule.of(sc)
    assert record["lives"] == [[s.crash_tick, "died", *crashed], [s.restart_tick, "revive", *crashed]]
    assert record["faults"]["log"] == [
        f"killed robots {crashed}",
        f"restarted robots {crashed}",
        "killed the server",
        "restarted the server",
    ]
