"""The Lévy-walk plugin in every harness: in process, lockstep (equal to in process), a
sweep with two workers and on a local Dask cluster, and a report against CPFA."""

import json
import math
from pathlib import Path

import pandas as pd
import pytest
from forage_levy import LevyWalk

from experiments.engine import run_trial
from experiments.report import report
from experiments.sweep import run_sweep
from experiments.sweep_file import load_sweep
from protocol.record import behaviour
from protocol.scenario import Scenario
from robot_agent.registry import check, installed

HERE = Path(__file__).parent
SMALL = Scenario(algorithm="levy", robots=4, arena_m=6.0, resources=10, seed=2, time_limit_s=600.0)


def test_the_installed_plugin_is_found_by_its_entry_point():
    c = check(SMALL)
    assert "levy" in installed() and c.cls is LevyWalk
    assert (c.dist, c.version) == ("forage-levy", "0.1.0")


@pytest.mark.slow
def test_it_forages_and_a_seed_gives_one_record():
    a, b = run_trial(SMALL), run_trial(SMALL)
    assert a["collected"] > 0 and a["controller_dist"] == "forage-levy"
    assert behaviour({**a, "wall_s": 0}) == behaviour({**b, "wall_s": 0})
    assert a["controller_params"]["mu"] == 2.0


def test_leg_lengths_follow_the_truncated_power_law():
    import numpy as np

    from forage_api import Setup

    params = check(SMALL).params(SMALL)._replace(max_leg_m=1e9)
    brain = LevyWalk(Setup(0, 0, SMALL, np.random.default_rng(1), params))
    legs = np.array([math.dist((0.0, 0.0), brain._leg(0.0, 0.0)) for _ in range(4000)])
    # clipped to the arena; below that, P(l > x) = (min_leg / x)^(mu - 1)
    for x in (0.4, 0.8, 1.6):
        assert abs((legs > x).mean() - params.min_leg_m / x) < 0.03


@pytest.mark.distributed
def test_lockstep_deployment_gives_the_inprocess_record():
    from deploy.launcher import Launcher
    from deploy.run import run_deployment

    expected = behaviour(run_trial(SMALL))
    record = run_deployment(Launcher(SMALL), callback_errors="raise")
    assert {k: record[k] for k in expected} == expected
    assert record["counters"].get("stalls", 0) == 0


@pytest.mark.slow
def test_a_sweep_against_cpfa_in_workers_and_on_dask_and_its_report(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    sweep = load_sweep(HERE / "small_sweep.toml")
    local = run_sweep(sweep, tmp_path / "workers.parquet", workers=2)
    assert len(local) == 8 and set(local["algorithm"]) == {"cpfa", "levy"}
    levy = local[local["algorithm"] == "levy"]
    assert {json.loads(p)["mu"] for p in levy["controller_params"]} == {2.0}  # as JSON text, like overrides
    assert set(levy["controller_dist"]) == {"forage-levy"}
    assert local.loc[local["algorithm"] == "cpfa", "controller_params"].isna().all()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        remote = run_sweep(sweep, tmp_path / "dask.parquet", dask=cl.scheduler_address)
    key = ["trial_key", "axis.algorithm", "axis.distribution"]
    cols = ["collected", "completion_time_s", "distance_m"]
    a, b = (f.sort_values(key).reset_index(drop=True)[key + cols] for f in (local, remote))
    pd.testing.assert_frame_equal(a, b)
    table, out, _ = report([tmp_path / "workers.parquet"], tmp_path / "report", make_plots=False)
    text = (out / "report.md").read_text()
    assert "levy" in text and "cpfa" in text
    assert set(table["algorithm"]) == {"cpfa", "levy"}
