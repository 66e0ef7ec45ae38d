"""The published results as committed: each table is what `forage report` (or its script)
makes of the committed runs, the runs say which commit made them and cover their sweep,
and today's code still gives their first trial."""

from pathlib import Path

import pandas as pd
import pytest

from experiments.report import report
from experiments.sweep import load_sweep

ROOT = Path(__file__).resolve().parent.parent
TABLES = ROOT / "docs" / "results"
# (experiments/<group>/<name>.toml, its runs in experiments/<group>/results/<name>.parquet,
# the table docs/results/<table>)
BATCHES = [
    ("paper", "exp2_tenths", "exp2_tenths.md"),
    ("paper", "exp3_arena", "exp3_arena.md"),
    ("paper", "exp1_resources", "exp1_resources.md"),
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


@pytest.mark.slow
@pytest.mark.parametrize("group, name, table", BATCHES, ids=IDS)
def test_today_s_code_gives_the_first_committed_trial(group, name, table):
    from experiments.sweep import run_one

    stored = pd.read_parquet(runs_of(group, name)).set_index("trial_key")
    trial = load_sweep(ROOT / "experiments" / group / f"{name}.toml").trials()[0]
    rec = run_one(trial.scenario)
    assert rec["collection_times_s"] == list(stored.loc[trial.key, "collection_times_s"])
