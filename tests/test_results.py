"""The published results as committed: each table is what `forage report` (or its script)
makes of the committed runs, the runs say which commit made them and cover their sweep,
and today's code still gives one trial of each."""

from pathlib import Path

import pandas as pd
import pytest

from experiments.report import report
from experiments.sweep_file import load_sweep

from script_loader import script

ROOT = Path(__file__).resolve().parent.parent
TABLES = ROOT / "docs" / "results"
# (experiments/<group>/<name>.toml, its runs in experiments/<group>/results/<name>.parquet,
# the table docs/results/<table>)
BATCHES = [
    ("paper", "exp2_tenths", "exp2_tenths.md"),
    ("paper", "exp3_arena", "exp3_arena.md"),
    ("paper", "exp1_resources", "exp1_resources.md"),
    ("gcfa_plus", "headline", "gcfa_plus/headline.md"),
    ("gcfa_plus", "arena", "gcfa_plus/arena.md"),
    ("faults", "upload_loss", "faults_upload_loss.md"),
    ("faults", "observation_loss", "faults_observation_loss.md"),
    ("faults", "crashes", "faults_crashes.md"),
    ("faults", "server_down", "faults_server_down.md"),
    ("gcfa_plus", "ablation", "gcfa_plus/ablation.md"),
]
IDS = [name for _, name, _ in BATCHES]


def runs_of(group: str, name: str) -> Path:
    return ROOT / "experiments" / group / "results" / f"{name}.parquet"


@pytest.mark.parametrize("group, name, table", BATCHES, ids=IDS)
def test_the_committed_runs_rebuild_the_published_table(tmp_path, group, name, table):
    _, out, _ = report(runs_of(group, name), tmp_path / "rep", make_plots=False)
    assert (out / "report.md").read_text() == (TABLES / table).read_text()


@pytest.mark.parametrize("group, name, table", BATCHES, ids=IDS)
def test_the_committed_runs_are_one_clean_commit_s_and_cover_the_sweep(group, name, table):
    runs = pd.read_parquet(runs_of(group, name))
    assert runs["git_commit"].nunique() == 1 and not runs["git_dirty"].any()
    sweep = load_sweep(ROOT / "experiments" / group / f"{name}.toml")
    assert set(runs["trial_key"]) == {t.key for t in sweep.trials()}


def test_the_ablation_step_table_is_what_the_committed_runs_give():
    from experiments.report import load

    table = script("ablation_table").table(load(runs_of("gcfa_plus", "ablation")))
    assert table in (ROOT / "docs" / "gcfa_plus.md").read_text()


@pytest.mark.slow
@pytest.mark.parametrize("group, name, table", BATCHES, ids=IDS)
def test_today_s_code_gives_a_committed_trial(group, name, table):
    """Of seed index 0, the trial that ran the shortest simulated time (the cheapest to
    run again): the same deliveries."""
    from experiments.sweep import run_one

    stored = pd.read_parquet(runs_of(group, name)).drop_duplicates("trial_key").set_index("trial_key")
    first = [t for t in load_sweep(ROOT / "experiments" / group / f"{name}.toml").trials() if t.index == 0]
    trial = min(first, key=lambda t: stored.loc[t.key, "sim_time_s"])
    rec = run_one(trial.scenario)
    assert rec["collection_times_s"] == list(stored.loc[trial.key, "collection_times_s"])


# -- the 100-seed comparison of scripts/paper_effect.py ------------------------------------------

PAPER_EFFECT = ROOT / "experiments" / "paper" / "results" / "paper_effect.csv"
CONFIGS, DISTS, SEEDS = ["faithful", "switches"], ["random", "clustered", "powerlaw"], 100


def test_the_paper_effect_table_and_output_are_what_the_committed_runs_give():
    import contextlib
    import io

    pe = script("paper_effect")
    rows = pe.load(PAPER_EFFECT)
    assert pe.markdown(rows, CONFIGS, DISTS, SEEDS) in (ROOT / "docs" / "results.md").read_text()
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        pe.report(rows, CONFIGS, DISTS, SEEDS)
    assert printed.getvalue() == (TABLES / "paper_effect_output.txt").read_text()


def test_the_paper_effect_runs_are_one_clean_commit_s_and_complete():
    runs = pd.read_csv(PAPER_EFFECT)
    keys = set(zip(runs["config"], runs["distribution"], runs["algorithm"], runs["seed"]))
    assert len(runs) == len(keys) == len(CONFIGS) * len(DISTS) * 2 * SEEDS
    assert runs["git_commit"].nunique() == 1 and not runs["git_dirty"].any()


@pytest.mark.slow
def test_today_s_code_gives_a_paper_effect_trial():
    """The trial that ran the shortest simulated time: the same end and 90 % time."""
    pe = script("paper_effect")
    runs = pd.read_csv(PAPER_EFFECT).sort_values(["completion_time_s", "config", "distribution", "algorithm", "seed"])
    first = runs.iloc[0]
    row = pe.one((first["config"], first["distribution"], first["algorithm"], int(first["seed"])))
    assert row["completion_time_s"] == first["completion_time_s"] and row["t90_s"] == first["t90_s"]
