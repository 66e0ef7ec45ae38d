"""The paper's experiments as committed: each published table is what `forage report`
makes of the committed runs, the runs say which commit made them, and today's code still
gives their first trial."""

from pathlib import Path

import pandas as pd
import pytest

from experiments.report import report
from experiments.sweep import load_sweep

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "experiments" / "paper"
TABLES = ROOT / "docs" / "results"
# experiments/paper/<name>.toml, its runs in experiments/paper/results/<name>.parquet
BATCHES = ["exp2_tenths", "exp3_arena", "exp1_resources"]


@pytest.mark.parametrize("name", BATCHES)
def test_the_committed_runs_rebuild_the_published_table(tmp_path, name):
    _, out, _ = report(PAPER / "results" / f"{name}.parquet", tmp_path / "rep", make_plots=False)
    assert (out / "report.md").read_text() == (TABLES / f"{name}.md").read_text()


@pytest.mark.parametrize("name", BATCHES)
def test_the_committed_runs_are_one_clean_commit_s_and_cover_the_sweep(name):
    runs = pd.read_parquet(PAPER / "results" / f"{name}.parquet")
    assert runs["git_commit"].nunique() == 1 and not runs["git_dirty"].any()
    assert set(runs["trial_key"]) == {t.key for t in load_sweep(PAPER / f"{name}.toml").trials()}


@pytest.mark.slow
@pytest.mark.parametrize("name", BATCHES)
def test_today_s_code_gives_the_first_committed_trial(name):
    from experiments.sweep import run_one

    stored = pd.read_parquet(PAPER / "results" / f"{name}.parquet").set_index("trial_key")
    trial = load_sweep(PAPER / f"{name}.toml").trials()[0]
    rec = run_one(trial.scenario)
    assert rec["collection_times_s"] == list(stored.loc[trial.key, "collection_times_s"])
