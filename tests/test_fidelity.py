"""The ARGoS reference, re-read without ARGoS: committed ARGoS logs convert to records, they
ran on our own layouts and start lattice, and the simulator comparison pairs and reports them."""

import json
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from experiments import fidelity
from experiments.argos_records import LogError, record_from_log, versions_of
from experiments.report import report
from experiments.sweep import flat_row
from experiments.sweep_file import load_sweep
from protocol.seeds import LAYOUT, streams
from world.core import place_resources, start_lattice

from script_loader import script

ARGOS_LOGS = Path(__file__).parent / "data" / "argos"


def small_trials():
    return load_sweep(ARGOS_LOGS / "small.toml").trials()


def versions():
    return versions_of((ARGOS_LOGS / "versions.txt").read_text())


def test_the_committed_argos_runs_used_our_layout_and_start_lattice():
    for trial in small_trials():
        sc = trial.scenario
        ran = ARGOS_LOGS / str(sc.seed)
        layout = np.loadtxt(ran / "layout.txt", ndmin=2)
        assert np.allclose(layout, place_resources(sc, streams(sc)[LAYOUT]), atol=1e-9)
        bots = ET.parse(ran / "experiment.xml").getroot().findall(".//foot-bot")
        placed = [tuple(map(float, b.find("body").get("position").split(",")[:2])) for b in bots]
        lattice = start_lattice(sc.robots, sc.params.robot.start_spacing_m)
        assert np.allclose(placed, lattice, atol=1e-6)


def test_a_committed_argos_log_converts_to_a_record_of_our_format():
    by_index = {}
    for trial in small_trials():
        log = json.loads((ARGOS_LOGS / str(trial.scenario.seed) / "deliveries.json").read_text())
        rec = record_from_log(trial.scenario, log, versions(), wall_s=1.0)
        row = flat_row(trial, rec, "argos_small")
        assert row["harness"] == "argos" and row["scenario_hash"] == trial.scenario.hash()
        assert row["collection_times_s"] == sorted(log["delivery_s"])
        assert row["argos_commit"] == "2665c35d5d30c0f5f57f5cf2518d27a57c1fb20d"
        assert row["cpfa_argos_commit"] == "18fc0d9813e37bcc01c54ec9896435f1038f4295"
        by_index[trial.index] = row
    # index 0 ran out of time with 5 of 6 delivered; index 1 delivered all 6
    censored, complete = by_index[0], by_index[1]
    assert censored["censored"] and pd.isna(censored["completion_time_s"]) and censored["collected"] == 5
    assert censored["fraction_times_s"][7:] == [577.0625, None, None]  # 80 %: the fifth of six
    assert not complete["censored"] and complete["completion_time_s"] == 2107.9375
    assert complete["fraction_times_s"][4] == 704.5625  # 50 %: the third of six


def test_a_log_s_deliveries_become_the_record_s_as_ours_are_made():
    sc = small_trials()[0].scenario
    log = {"resources": 6, "sim_time_s": 10, "delivery_s": [7.5, 5.0, 7.5]}
    log["deliveries"] = [[7.5, 2, 1.0, -2.0, 6.0], [5.0, 0, 0.5, 0.25, 1.0], [7.5, 1, -1.0, 2.0, 2.0]]
    rec = record_from_log(sc, log, versions(), wall_s=1.0)
    assert rec["deliveries"] == [[5.0, 0, 0, 0.5, 0.25], [7.5, 1, 0, -1.0, 2.0], [7.5, 2, 0, 1.0, -2.0]]
    assert rec["collected_by"] == [0, 1, 2] and rec["collection_times_s"] == [5.0, 7.5, 7.5]
    assert "deliveries" not in record_from_log(sc, {**log, "deliveries": None}, versions(), wall_s=1.0)


@pytest.mark.parametrize(
    "log, says",
    [
        ([], "mapping"),
        ({"resources": 6, "sim_time_s": 10}, "mapping"),
        ({"resources": 7, "sim_time_s": 10, "delivery_s": []}, "7"),
        ({"resources": 6, "sim_time_s": 10, "delivery_s": [-1]}, "-1"),
        ({"resources": 6, "sim_time_s": 10, "delivery_s": [1e9]}, "1000000000"),
        ({"resources": 6, "sim_time_s": 10, "delivery_s": ["5"]}, "'5'"),
        ({"resources": 6, "sim_time_s": 10, "delivery_s": [True]}, "True"),
        ({"resources": 6, "sim_time_s": 10, "delivery_s": [1.0] * 7}, "7 deliveries"),
        ({"resources": 6, "sim_time_s": "x", "delivery_s": []}, "sim_time_s"),
        ({"resources": 6, "sim_time_s": 10, "delivery_s": [5.0], "deliveries": []}, "expected 1 rows"),
        ({"resources": 6, "sim_time_s": 10, "delivery_s": [5.0], "deliveries": [[5.0, 99, 0, 0, 1]]}, "not \\[time_s"),
        ({"resources": 6, "sim_time_s": 10, "delivery_s": [5.0], "deliveries": [[5.0, 1.5, 0, 0, 1]]}, "not \\[time_s"),
        ({"resources": 6, "sim_time_s": 10, "delivery_s": [5.0], "deliveries": [[5.0, 1, 9e9, 0, 1]]}, "outside"),
        ({"resources": 6, "sim_time_s": 10, "delivery_s": [5.0], "deliveries": [[5.0, 1, 0, 0, 6.0]]}, "after"),
        (
            {"resources": 6, "sim_time_s": 10, "delivery_s": [5.0], "deliveries": [[4.0, 1, 0, 0, 1]]},
            "not the delivery",
        ),
    ],
)
def test_a_log_that_our_loop_functions_could_not_have_written_is_refused(log, says):
    sc = small_trials()[0].scenario
    with pytest.raises(LogError, match=says):
        record_from_log(sc, log, versions(), wall_s=1.0)


def rows(harness, completions, seeds=None, profile=None, fractions=None):
    seeds = seeds if seeds is not None else list(range(len(completions)))
    n = len(completions)
    return pd.DataFrame(
        {
            "harness": harness,
            "algorithm": "cpfa",
            "distribution": "random",
            "robots": 16,
            "arena_m": 14.0,
            "resources": 48,
            "seed": seeds,
            "seed_index": list(range(n)),
            "time_limit_s": 20000.0,
            "completion_time_s": completions,
            "censored": [False] * n,
            "fraction_times_s": fractions
            if fractions is not None
            else [[c / 10 * k for k in range(1, 11)] for c in completions],
            "sim_time_s": completions,
            "wall_s": [c / 100 for c in completions],
            "overrides": json.dumps({"world.profile": profile} if profile else {}),
        }
    )


def test_the_comparison_pairs_ours_with_argos_on_the_same_seed_and_names_the_halves():
    rng = np.random.default_rng(7)
    argos_t = rng.uniform(2000, 5000, 40)
    ours = rows("inprocess", list(argos_t * 1.25))
    argos = rows("argos", list(argos_t))
    # ARGoS rows in another order, and one of another seed that pairs with nothing
    argos = pd.concat([argos.iloc[::-1], rows("argos", [99999.0], seeds=[123456])], ignore_index=True)
    argos.loc[argos["seed"] == 123456, "seed_index"] = 0
    table = fidelity.compare(pd.concat([ours, argos], ignore_index=True))
    assert list(table["half"]) == ["calibration", "held-out"]
    assert list(table["pairs"]) == [20, 20]
    for _, r in table.iterrows():
        assert r["ratio"] == pytest.approx(1.25) and r["ratio_lo"] == pytest.approx(1.25)
        assert r["ratio_50"] == pytest.approx(1.25)
        assert r["speed_ours"] == pytest.approx(100) and r["speed_argos"] == pytest.approx(100)
        assert not r["meets_target"]


def test_a_world_equal_to_argos_meets_the_target_and_profiles_are_reported_apart():
    t = list(np.linspace(2000, 4000, 20))
    frame = pd.concat(
        [rows("argos", t), rows("inprocess", [x * 1.3 for x in t]), rows("inprocess", t, profile="argos")],
        ignore_index=True,
    )
    table = fidelity.compare(frame).set_index(["world", "half"])
    assert table.loc[("argos", "held-out"), "meets_target"]
    assert table.loc[("argos", "held-out"), "a12"] == pytest.approx(0.5)
    assert not table.loc[("default", "held-out"), "meets_target"]
    assert table.loc[("default", "held-out"), "a12"] > 0.5  # ours slower


def test_a_sweeps_variants_of_one_world_are_reported_apart():
    t = list(np.linspace(2000, 4000, 20))
    whole, switched = rows("inprocess", t, profile="argos"), rows("inprocess", [x * 1.2 for x in t], profile="argos")
    switched["axis.variant"] = "-walk"
    table = fidelity.compare(pd.concat([rows("argos", t), whole, switched], ignore_index=True))
    ratios = table[table["half"] == "held-out"].set_index("world")["ratio"]
    assert ratios.to_dict() == pytest.approx({"argos": 1.0, "argos -walk": 1.2})


def test_forage_report_on_ours_and_argos_files_writes_the_simulator_table(tmp_path):
    t = list(np.linspace(2000, 4000, 10))
    rows("inprocess", [x * 0.8 for x in t]).to_parquet(tmp_path / "ours.parquet")
    rows("argos", t).to_parquet(tmp_path / "argos.parquet")
    table, out, _ = report([tmp_path / "ours.parquet", tmp_path / "argos.parquet"], tmp_path / "rep")
    md = (out / "report.md").read_text()
    assert "our world against ARGoS" in md
    assert "| random | default | held-out | 5 |" in md
    assert table["ratio"].tolist() == pytest.approx([0.8, 0.8])


FIDELITY = Path(__file__).resolve().parent.parent / "experiments" / "fidelity"
RUNS = [FIDELITY / "results" / f for f in ("ours.parquet", "profile.parquet", "argos.parquet")]
TABLE = Path(__file__).resolve().parent.parent / "docs" / "results" / "cpfa_argos.md"


@pytest.mark.parametrize(
    "runs, table",
    [
        (RUNS, TABLE),
        (
            [FIDELITY / "results" / f for f in ("profile_items.parquet", "profile.parquet", "argos.parquet")],
            TABLE.parent / "profile_items.md",
        ),
        (
            [FIDELITY / "results" / f for f in ("profile_candidates.parquet", "profile.parquet", "argos.parquet")],
            TABLE.parent / "profile_candidates.md",
        ),
        (
            [FIDELITY / "results" / f for f in ("gcfa_profile.parquet", "gcfa_argos.parquet")],
            TABLE.parent / "gcfa_argos.md",
        ),
        (
            [FIDELITY / "results" / f for f in ("argos.parquet", "gcfa_argos.parquet")],
            TABLE.parent / "gcfa_in_argos.md",
        ),
        (
            [FIDELITY / "results" / f for f in ("profile.parquet", "gcfa_profile.parquet")],
            TABLE.parent / "gcfa_in_profile.md",
        ),
        ([FIDELITY / "results" / "exp2_argos.parquet"], TABLE.parent / "exp2_argos.md"),
        ([FIDELITY / "results" / "exp2_argos_shipped.parquet"], TABLE.parent / "exp2_argos_shipped.md"),
        (
            [FIDELITY / "results" / f for f in ("exp2_profile.parquet", "exp2_argos.parquet")],
            TABLE.parent / "exp2_profile_vs_argos.md",
        ),
        (
            [FIDELITY / "results" / f for f in ("exp2_shipped_profile.parquet", "exp2_argos_shipped.parquet")],
            TABLE.parent / "exp2_shipped_vs_argos.md",
        ),
        ([FIDELITY / "results" / "exp2_argos_nowalls.parquet"], TABLE.parent / "exp2_argos_nowalls.md"),
        (
            [FIDELITY / "results" / f for f in ("exp2_profile_nowalls.parquet", "exp2_argos_nowalls.parquet")],
            TABLE.parent / "exp2_nowalls_vs_argos.md",
        ),
    ],
)
def test_the_committed_runs_rebuild_the_published_comparison(tmp_path, runs, table):
    """docs/results/cpfa_argos.md and profile_items.md are what `forage report` makes of
    the committed runs."""
    _, out, _ = report(runs, tmp_path / "rep")
    assert (out / "report.md").read_text() == table.read_text()


ARGOS_BATCHES = [  # (committed runs, their sweep file, the controller each algorithm ran)
    ("argos", "cpfa_argos", None),
    ("gcfa_argos", "gcfa_argos", {"gcfa": "ours, grid on"}),
    ("shipped_argos", "shipped_argos", {"cpfa": "CPFA-ARGoS"}),
    ("exp2_argos", "exp2_argos", {"cpfa": "ours, grid off", "gcfa": "ours, grid on"}),
    ("exp2_argos_shipped", "exp2_argos_shipped", {"cpfa": "ours, grid off", "gcfa": "ours, grid on"}),
    ("exp2_argos_nowalls", "exp2_argos_nowalls", {"cpfa": "ours, grid off", "gcfa": "ours, grid on"}),
    ("where_argos", "where_argos", {"cpfa": "ours, grid off", "gcfa": "ours, grid on"}),
]


@pytest.mark.parametrize("runs, sweep, controller", ARGOS_BATCHES)
def test_the_committed_argos_runs_name_both_commits_and_cover_each_layout_once(runs, sweep, controller):
    argos = pd.read_parquet(FIDELITY / "results" / f"{runs}.parquet")
    assert set(argos["harness"]) == {"argos"}
    assert set(argos["argos_commit"]) == {versions()["argos3"]}
    assert set(argos["cpfa_argos_commit"]) == {versions()["cpfa-argos"]}
    assert argos["git_commit"].nunique() == 1  # the harness's commit
    assert set(argos["trial_key"]) == {t.key for t in load_sweep(FIDELITY / f"{sweep}.toml").trials()}
    if controller:  # (the first runs, from a tree with changes, predate these fields)
        ran = argos.groupby("algorithm")["argos_controller"].unique().map(set).to_dict()
        assert ran == {alg: {c} for alg, c in controller.items()}
        assert set(argos["argos_version"]) == {"3.0.0-beta53"}
        assert not argos["git_dirty"].any()


def shortest_first(runs: str, sweep: Path, count: int = 1, algorithm: str | None = None):
    """A committed batch's runs by trial key, and its ``count`` seed-index-0 trials (of
    ``algorithm``, if named) that ran the shortest (the cheapest to run again), shortest first."""
    stored = pd.read_parquet(FIDELITY / "results" / f"{runs}.parquet").set_index("trial_key")
    first = [t for t in load_sweep(sweep).trials() if t.index == 0 and algorithm in (None, t.scenario.algorithm)]
    return stored, sorted(first, key=lambda t: stored.loc[t.key, "sim_time_s"])[:count]


@pytest.mark.slow
@pytest.mark.parametrize(
    "sweep, runs, algorithm",
    [
        ("cpfa_argos.toml", "ours", None),
        ("cpfa_argos_profile.toml", "profile", None),
        ("exp2_profile.toml", "exp2_profile", None),
        ("profile_items.toml", "profile_items", None),
        ("profile_replicate.toml", "profile_replicate", None),
        ("gcfa_argos_profile.toml", "gcfa_profile", None),
        ("shipped_profile.toml", "shipped_profile", None),
        ("exp2_shipped_profile.toml", "exp2_shipped_profile", None),
        ("exp2_profile_nowalls.toml", "exp2_profile_nowalls", None),
        ("exp2_profile_nowalls.toml", "exp2_profile_nowalls", "gcfa"),  # a GCFA brain's targets past the edge
        ("where_profile.toml", "where_profile", None),
        ("where_model.toml", "where_model", None),
        ("exp2_model.toml", "exp2_model", None),
        ("exp2_model_nowalls.toml", "exp2_model_nowalls", "gcfa"),
        ("exp2_shipped_model.toml", "exp2_shipped_model", None),
    ],
)
def test_our_committed_runs_are_what_this_code_gives(sweep, runs, algorithm):
    """A trial of each of our committed batches, run again (of seed index 0, the one that
    ran the shortest, of ``algorithm`` if named): the same deliveries."""
    from experiments.sweep import run_one

    stored, (trial,) = shortest_first(runs, FIDELITY / sweep, algorithm=algorithm)
    rec = run_one(trial.scenario)
    assert rec["collection_times_s"] == list(stored.loc[trial.key, "collection_times_s"])
    if "time_use" in rec:  # where the time went, tallied as then
        assert rec["time_use"] == json.loads(stored.loc[trial.key, "time_use"])


ARGOS_BUILD = os.environ.get("FORAGE_ARGOS_BUILD")


@pytest.mark.slow
@pytest.mark.skipif(not ARGOS_BUILD, reason="needs an ARGoS build (scripts/argos/build.sh) in FORAGE_ARGOS_BUILD")
@pytest.mark.parametrize("runs, sweep", [(r, s) for r, s, c in ARGOS_BATCHES if c])
def test_the_committed_argos_runs_are_what_this_harness_gives(runs, sweep):
    """Two trials of each committed ARGoS batch, run again in ARGoS with today's harness
    and controller (of seed index 0, the two that ran the shortest): the same deliveries,
    on a build of the commits the runs name."""
    run = script("argos/run")
    build = Path(ARGOS_BUILD).expanduser().resolve()
    built = versions_of((build / "versions.txt").read_text())
    stored, trials = shortest_first(runs, FIDELITY / f"{sweep}.toml", count=2)
    assert set(stored["argos_commit"]) == {built["argos3"]}
    assert set(stored["cpfa_argos_commit"]) == {built["cpfa-argos"]}
    for trial in trials:
        rec = run.run_one(trial.scenario, build, built)
        assert rec["argos_controller"] == stored.loc[trial.key, "argos_controller"]
        assert rec["collection_times_s"] == list(stored.loc[trial.key, "collection_times_s"]), trial.key


def test_the_committed_runs_rebuild_the_experiment_ii_table_in_every_world():
    """docs/results/exp2_worlds.md is what scripts/exp2_worlds.py makes of the committed
    runs, and docs/results.md shows that very table."""
    table = script("exp2_worlds").table()
    assert (TABLE.parent / "exp2_worlds.md").read_text() == table
    assert table in (TABLE.parent.parent / "results.md").read_text()


def test_the_committed_runs_rebuild_the_model_fit_table_and_its_runs_are_argos_s_layouts():
    """docs/results/model_fit.md is what scripts/model_fit.py makes of the committed runs,
    docs/results.md shows it, and each batch under the model ran its ARGoS partner's layouts."""
    fit = script("model_fit")
    table = fit.table()
    assert (TABLE.parent / "model_fit.md").read_text() == table
    assert table in (TABLE.parent.parent / "results.md").read_text()
    for _, argos, _, model in fit.SETUPS:
        theirs = pd.read_parquet(FIDELITY / "results" / f"{argos}.parquet").set_index(["seed", "algorithm"])
        ours = pd.read_parquet(FIDELITY / "results" / f"{model}.parquet")
        assert not ours["git_dirty"].any() and ours["git_commit"].nunique() == 1
        assert set(ours["trial_key"]) == {t.key for t in load_sweep(FIDELITY / f"{model}.toml").trials()}
        assert all(key in theirs.index for key in zip(ours["seed"], ours["algorithm"]))


def test_the_committed_runs_rebuild_the_setup_table_and_its_pairs_are_the_same_layouts():
    """docs/results/exp2_setups.md is what scripts/exp2_setups.py makes of the committed
    runs, docs/results.md shows it, and each wall-less batch ran the same layouts as the
    first seed indices of its harness-setup batch, without walls."""
    setups = script("exp2_setups")
    table = setups.table()
    assert (TABLE.parent / "exp2_setups.md").read_text() == table
    assert table in (TABLE.parent.parent / "results.md").read_text()
    for _, harness, nowalls, _ in setups.WORLDS:
        walled = load_sweep(FIDELITY / f"{harness}.toml").trials()
        bare = load_sweep(FIDELITY / f"{nowalls}.toml").trials()
        seeds = {(t.index, t.scenario.distribution): t.scenario.seed for t in walled}
        assert all(seeds[(t.index, t.scenario.distribution)] == t.scenario.seed for t in bare)
        assert {t.scenario.params.world.walls for t in bare} == {False}
        assert {t.scenario.params.world.walls for t in walled} == {True}


def test_the_committed_runs_rebuild_where_the_time_goes_and_say_who_delivered_what():
    """docs/results/where_time_goes.md is what scripts/where_time_goes.py makes of the
    committed runs, docs/results.md shows its tables; every run of both batches names each
    delivery's robot and place, each of the layout's resources once; and ARGoS's runs,
    whose loop functions now track who carries what, are the very runs of exp2_argos and
    exp2_argos_nowalls on the same layouts (the tracking changes nothing)."""
    table = script("where_time_goes").table()
    assert (TABLE.parent / "where_time_goes.md").read_text() == table
    shown = (TABLE.parent.parent / "results.md").read_text()
    assert all(part.strip() in shown for part in table.split("\n\n"))  # its three tables
    for name in ("where_argos", "where_profile", "where_model"):
        runs = pd.read_parquet(FIDELITY / "results" / f"{name}.parquet").set_index("trial_key")
        assert not runs["git_dirty"].any() and ("error" not in runs or runs["error"].isna().all())
        for trial in load_sweep(FIDELITY / f"{name}.toml").trials():
            sc, run = trial.scenario, runs.loc[trial.key]
            deliveries = json.loads(run["deliveries"])
            assert [d[0] for d in deliveries] == list(run["collection_times_s"])
            layout = place_resources(sc, streams(sc)[LAYOUT])
            if not run["censored"]:  # each of the layout's resources delivered once
                got = np.array(sorted((d[3], d[4]) for d in deliveries))
                assert np.allclose(got, np.array(sorted(map(tuple, layout))), atol=1e-5)
    where = pd.read_parquet(FIDELITY / "results" / "where_argos.parquet")
    for walls, batch in ((True, "exp2_argos"), (False, "exp2_argos_nowalls")):
        before = pd.read_parquet(FIDELITY / "results" / f"{batch}.parquet")
        before = before[before["distribution"] == "random"].set_index(["seed", "algorithm"])["collection_times_s"]
        now = where[where["axis.world.walls"] == walls].set_index(["seed", "algorithm"])["collection_times_s"]
        assert len(now) == 60 and all(list(now[k]) == list(before[k]) for k in now.index)


def test_argos_s_time_use_counts_what_its_controller_counts():
    """The time use our ARGoS loop functions tally from the controller's phase agrees with
    the controller's own counters, run by run: finds and give-ups in and out of a block,
    blocks finished; and in both worlds every find is counted once, in some phase."""
    pairs = {"finds.spiral": "finds_in_block", "finds.searching": "finds_walking"}
    pairs.update({"give_ups.spiral": "give_ups_in_block", "give_ups.searching": "give_ups_walking"})
    pairs["blocks_finished"] = "blocks_finished"
    for name in ("where_argos", "where_profile", "where_model"):
        runs = pd.read_parquet(FIDELITY / "results" / f"{name}.parquet")
        for _, run in runs.iterrows():
            use, counted = json.loads(run["time_use"]), json.loads(run["counters"])
            assert sum(v for k, v in use.items() if k.startswith("finds.")) == run["collected"]
            if name == "where_argos" and run["algorithm"] == "gcfa":
                assert {k: use.get(k, 0) for k in pairs} == {k: counted.get(c, 0) for k, c in pairs.items()}


def test_the_cluster_figures_follow_each_cluster_by_its_own_deliveries():
    # cluster k (resources 12k .. 12k+11) found at 100k + 100 and drained a resource every
    # 10 s, except the last-found cluster's last resource, 400 s after its eleventh
    times = np.concatenate([100 * k + 100 + 10 * np.arange(12.0) for k in range(4)])
    times[47] += 390
    d = script("fidelity_clusters").drain(times[::-1].copy().reshape(4, 12)[::-1].reshape(-1))
    assert [d[f"found {k}"] for k in range(1, 5)] == [100, 200, 300, 400]
    assert d["last: first 6"] == 50 and d["last: last 6"] == 60 + 390
    assert d["longest last wait"] == 400 and d["completion"] == 400 + 110 + 390


def test_a_replicate_identical_to_its_reference_meets_the_target():
    t = list(np.linspace(2000, 4000, 20))
    table = script("fidelity_noise").against_itself(rows("inprocess", t), rows("inprocess", t, profile="argos"))
    assert len(table) == 1 and table.loc[0, "pairs"] == 20
    assert table.loc[0, "ratio"] == pytest.approx(1.0) and table.loc[0, "meets_target"]


def test_identical_runs_meet_the_target_in_every_draw_and_a_wide_spread_in_few():
    noise = script("fidelity_noise")
    rng = np.random.default_rng(3)
    ref = rng.uniform(2000, 6000, 60)
    shares = np.linspace(0.1, 0.9, 3)[None, :] * ref[:, None]
    assert noise.share_meeting(ref, ref.copy(), shares, shares.copy(), 40, 20, rng) == 1.0
    wide = ref * rng.lognormal(0, 0.6, 60)  # the same layouts, runs that differ by about 60 %
    assert noise.share_meeting(ref, wide, shares, shares * (wide / ref)[:, None], 40, 20, rng) < 0.5


def test_argos_runs_alone_are_reported_algorithm_against_algorithm(tmp_path):
    t = list(np.linspace(2000, 4000, 10))
    runs = pd.concat(
        [rows("argos", t).assign(algorithm="cpfa"), rows("argos", [x * 0.5 for x in t]).assign(algorithm="gcfa")]
    )
    runs.to_parquet(tmp_path / "argos.parquet")
    table, out, _ = report(tmp_path / "argos.parquet", tmp_path / "rep", make_plots=False)
    md = (out / "report.md").read_text()
    assert "| gcfa | 10 | 0 | 1500 |" in md and "our world against ARGoS" not in md
    assert table.set_index("algorithm").loc["gcfa", "ratio"] == pytest.approx(0.5)
    assert "| – |" in md  # no oracle bound in ARGoS's records, and none made up


def test_a_run_pairs_only_with_argos_s_run_of_its_algorithm_and_a_check_has_no_halves():
    t = list(np.linspace(2000, 4000, 20))
    argos_cpfa = rows("argos", [x * 3 for x in t]).assign(algorithm="cpfa", sweep="gcfa_argos")
    argos_gcfa = rows("argos", t).assign(algorithm="gcfa", sweep="gcfa_argos")
    ours = rows("inprocess", [x * 1.1 for x in t], profile="argos").assign(algorithm="gcfa", sweep="gcfa_profile")
    table = fidelity.compare(pd.concat([argos_cpfa, argos_gcfa, ours], ignore_index=True))
    assert table[["world", "half", "pairs"]].values.tolist() == [["argos (gcfa)", "all", 20]]
    assert table["ratio"].tolist() == pytest.approx([1.1])


def test_a_report_compares_algorithms_on_the_seeds_both_ran_and_says_what_it_left_out(tmp_path):
    t = list(np.linspace(2000, 4000, 10))
    cpfa, gcfa = rows("argos", t).assign(algorithm="cpfa"), rows("argos", t[:4]).assign(algorithm="gcfa")
    pd.concat([cpfa, gcfa]).to_parquet(tmp_path / "runs.parquet")
    table, out, _ = report(tmp_path / "runs.parquet", tmp_path / "rep", make_plots=False)
    assert "6 runs of other seeds left out" in (out / "report.md").read_text()
    assert table.set_index("algorithm")["n"].to_dict() == {"cpfa": 4, "gcfa": 4}
    assert table.set_index("algorithm").loc["cpfa", "median_s"] == pytest.approx(np.median(t[:4]))
