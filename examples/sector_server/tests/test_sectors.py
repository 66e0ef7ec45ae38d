"""The sector-assignment server plugin in every harness: in process, a lockstep
deployment under the chaos plan (equal to in process: the restarted server went on
from its store), a paced one under it, and a sweep in workers and on Dask."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from forage_sectors import SectorServer

from central_server import strategies
from central_server.server import CentralServer
from central_server.sqlite_store import SqliteStore
from experiments.engine import run_trial
from experiments.sweep import run_sweep
from experiments.sweep_file import load_sweep
from protocol.messages import NestTruth, ServerRequest
from protocol.record import behaviour
from protocol.scenario import Scenario, ScenarioError, load_fault_plan

HERE = Path(__file__).parent
ROOT = HERE.parents[2]
SMALL = Scenario(algorithm="gcfa", server="sectors", robots=4, arena_m=6.0, resources=10, seed=2, time_limit_s=600.0)


def test_the_installed_strategy_is_found_by_its_entry_point_and_its_parameters_checked():
    s = strategies.check(SMALL)
    assert "sectors" in strategies.SERVERS.installed() and s.cls is SectorServer
    assert (s.dist, s.version) == ("forage-sectors", "0.1.0")
    assert s.params(SMALL.with_overrides(**{"strategy.sectors": 6})).sectors == 6
    with pytest.raises(ScenarioError, match=r"strategy\.sectors: 0 is outside \[1, 64\]"):
        strategies.check(SMALL.with_overrides(**{"strategy.sectors": 0}))
    with pytest.raises(ScenarioError, match="strategy.rings: 'sectors' declares no such parameter"):
        strategies.check(SMALL.with_overrides(**{"strategy.rings": 2}))


def _asks(server: CentralServer, visit: int, robots=range(4)):
    out = []
    for rid in robots:
        req = ServerRequest(robot_id=rid, boot_id=0, trip=visit, want_block=True)
        out.append(server.handle(req, NestTruth(True, visit, visit * 100, {}), float(visit)))
    return out


def test_each_robot_is_given_its_sectors_in_turn_and_a_restarted_server_goes_on(tmp_path):
    sc = SMALL.with_overrides(**{"strategy.sectors": 4})
    whole = CentralServer(sc, np.random.default_rng(5), SqliteStore(tmp_path / "a.sqlite", sc.hash()))
    want = [_asks(whole, v) for v in (1, 2, 3)]
    n = whole.grid.n
    for replies in want:
        assert all(r.acked and r.block is not None and 0 <= min(r.block) and max(r.block) < n for r in replies)
    # robot 0 is sent to sectors 0, 1, 2: its blocks go round the nest
    angles = [np.arctan2(r[0].block[1] + 0.5 - n / 2, r[0].block[0] + 0.5 - n / 2) % (2 * np.pi) for r in want]
    assert [int(a // (np.pi / 2)) for a in angles] == [0, 1, 2]
    assert [r[0].fields for r in want] == [{"sector": 0}, {"sector": 1}, {"sector": 2}]  # what the brain hears
    first = CentralServer(sc, np.random.default_rng(5), SqliteStore(tmp_path / "b.sqlite", sc.hash()))
    assert _asks(first, 1) == want[0]
    first.store.close()
    again = CentralServer(sc, np.random.default_rng(99), SqliteStore(tmp_path / "b.sqlite", sc.hash()))
    assert again.rng_restored and again.strategy.given == {0: 1, 1: 1, 2: 1, 3: 1}
    assert [_asks(again, v) for v in (2, 3)] == want[1:]


def test_a_strategy_state_the_store_refused_is_taken_back(tmp_path):
    server = CentralServer(SMALL, np.random.default_rng(0), SqliteStore(tmp_path / "s.sqlite", SMALL.hash()))
    _asks(server, 1)
    server.store.close()
    assert not any(r.acked for r in _asks(server, 2))
    assert server.strategy.given == {0: 1, 1: 1, 2: 1, 3: 1} and server.audit()


@pytest.mark.slow
def test_it_forages_and_a_seed_gives_one_record():
    a, b = run_trial(SMALL), run_trial(SMALL)
    assert a["collected"] > 0 and a["server_strategy"] == "sectors" and a["server_dist"] == "forage-sectors"
    assert a["server_params"] == {"sectors": 4} and "controller_dist" not in a
    assert behaviour({**a, "wall_s": 0}) == behaviour({**b, "wall_s": 0})
    gcfa = run_trial(SMALL.replace(server=""))
    assert gcfa["server_strategy"] == "gcfa" and gcfa["collection_times_s"] != a["collection_times_s"]


SEARCHER = SMALL.replace(algorithm="sector_searcher", time_limit_s=1500.0)


def test_its_brain_searches_the_blocks_it_is_given_and_its_uploads_are_stored():
    record = run_trial(SEARCHER)
    c = record["counters"]
    assert record["collected"] > 0 and "brain_faults" not in record and record["controller_dist"] == "forage-sectors"
    assert c["blocks"] > 0 and c["uploads.accepted"] > 0 and c.get("rejected", 0) == 0


@pytest.mark.distributed
def test_its_brain_in_lockstep_gives_the_inprocess_record():
    from deploy.launcher import Launcher
    from deploy.run import run_deployment

    sc = SEARCHER.replace(time_limit_s=600.0)
    expected = behaviour(run_trial(sc))
    record = run_deployment(Launcher(sc), callback_errors="raise")
    assert {k: record[k] for k in expected} == expected


@pytest.mark.slow
def test_its_brain_passes_check_controller_in_process():
    from experiments.controller_check import run_checks, small

    rows = run_checks(small("sector_searcher").replace(server="sectors"), skip=("lockstep", "paced"))
    assert [r.check for r in rows if not r.held] == [], rows


@pytest.mark.distributed
def test_lockstep_under_the_chaos_plan_gives_the_inprocess_record():
    """The server is killed and restarted mid-run: equal to the in-process record only if
    the restarted one goes on with each robot's next sector (its stored state)."""
    from deploy.launcher import Launcher
    from deploy.run import run_deployment

    sc = load_fault_plan(ROOT / "deploy" / "faults" / "chaos.toml", SMALL)
    expected = behaviour(run_trial(sc))
    record = run_deployment(Launcher(sc), callback_errors="raise")
    assert {k: record[k] for k in expected} == expected
    assert record["processes"]["server_restarts"] == 1 and record["server"]["audit"]
    assert record["server"]["counters"]["strategy_restored"] == 1


@pytest.mark.distributed
def test_a_paced_run_under_the_chaos_plan_keeps_every_invariant():
    from deploy.launcher import Launcher
    from deploy.run import run_deployment

    sc = load_fault_plan(ROOT / "deploy" / "faults" / "chaos.toml", SMALL.replace(time_limit_s=400.0))
    record = run_deployment(Launcher(sc, clock="paced", speed=40.0))
    assert record["server_strategy"] == "sectors" and record["processes"]["server_restarts"] == 1
    server = record["server"]
    assert server["audit"] and server["counters"]["strategy_restored"] == 1  # it went on from its store
    assert record["audit"]["ok"], record["audit"]


@pytest.mark.slow
def test_a_sweep_against_gcfa_s_server_in_workers_and_on_dask(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    sweep = load_sweep(HERE / "small_sweep.toml")
    local = run_sweep(sweep, tmp_path / "workers.parquet", workers=2)
    assert len(local) == 4 and set(local["server_strategy"]) == {"gcfa", "sectors"}
    assert set(local.loc[local["server_strategy"] == "sectors", "server_dist"]) == {"forage-sectors"}
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        remote = run_sweep(sweep, tmp_path / "dask.parquet", dask=cl.scheduler_address)
    key = ["trial_key", "axis.server"]
    cols = ["collected", "completion_time_s", "distance_m"]
    a, b = (f.sort_values(key).reset_index(drop=True)[key + cols] for f in (local, remote))
    pd.testing.assert_frame_equal(a, b)


def test_forage_params_lists_the_strategy_s_own_parameters(capsys):
    from forage.cli import main

    assert main(["params", "--server", "sectors"]) == 0
    out = capsys.readouterr().out
    assert "strategy.sectors" in out and "wedges of the arena around the nest" in out and "[1, 64]" in out
