"""`forage report` on what a user hands it: runs of several scenarios, the same runs twice,
and groups in which nothing finished."""

import json

import numpy as np
import pandas as pd
import pytest

from experiments.report import NONE_FINISHED, report
from forage.cli import main


def runs(algorithm: str, completions, robots: int = 16, limit: float = 5000.0) -> pd.DataFrame:
    """Rows as forage sweep writes them, one trial per completion time (None: censored)."""
    n = len(completions)
    done = [c is not None for c in completions]
    return pd.DataFrame(
        {
            "harness": "inprocess",
            "algorithm": algorithm,
            "distribution": "random",
            "robots": robots,
            "arena_m": 14.0,
            "resources": 48,
            "seed": list(range(n)),
            "seed_index": list(range(n)),
            "time_limit_s": limit,
            "completion_time_s": [c if c is not None else np.nan for c in completions],
            "censored": [not d for d in done],
            "fraction_times_s": [
                [c / 10 * k for k in range(1, 11)] if c is not None else [100.0] + [None] * 9 for c in completions
            ],
            "oracle_s": 500.0,
            "overrides": json.dumps({}),
            "trial_key": [f"{algorithm}{robots}:{s}" for s in range(n)],
            "axis.distribution": "random",
        }
    )


def write(path, *frames):
    pd.concat(frames, ignore_index=True).to_parquet(path)
    return path


def pair(robots: int = 16):
    t = list(np.linspace(2000, 4000, 6))
    return runs("cpfa", t, robots), runs("gcfa", [x * 0.8 for x in t], robots)


def test_runs_of_two_scenarios_get_a_table_and_plots_each_titled_by_their_own_file(tmp_path):
    a, b = write(tmp_path / "tiny.parquet", *pair(16)), write(tmp_path / "other.parquet", *pair(8))
    table, out, made = report([a, b], tmp_path / "rep")
    assert {p.parent.name for p in made} == {"base-1", "base-2"} and all(p.exists() for p in made)
    md = (out / "report.md").read_text()
    titles = [line for line in md.splitlines() if line.startswith("## ")]
    assert len(titles) == 2
    assert "(from tiny.parquet)" in titles[0] and "other.parquet" not in titles[0]
    assert "(from other.parquet)" in titles[1] and "tiny.parquet" not in titles[1]
    assert sorted(table["files"].unique()) == ["other.parquet", "tiny.parquet"]


def test_forage_report_of_two_scenarios_with_plots_exits_0(tmp_path, capsys):
    a, b = write(tmp_path / "tiny.parquet", *pair(16)), write(tmp_path / "other.parquet", *pair(8))
    assert main(["report", str(a), str(b), "--out-dir", str(tmp_path / "rep")]) == 0
    out = capsys.readouterr().out
    assert "tiny.parquet: " in out and "other.parquet: " in out and "tiny.parquet + other.parquet" not in out


def test_the_same_runs_given_twice_count_once_and_the_report_says_so(tmp_path):
    a = write(tmp_path / "a.parquet", *pair())
    copy = tmp_path / "copy.parquet"
    copy.write_bytes(a.read_bytes())
    once, _, _ = report(a, tmp_path / "one", make_plots=False)
    twice, out, _ = report([a, copy], tmp_path / "two", make_plots=False)
    assert twice["n"].tolist() == once["n"].tolist() == [6, 6]
    assert twice["p_holm"].dropna().tolist() == once["p_holm"].dropna().tolist()
    assert "12 runs given more than once, the same trial key, counted once" in (out / "report.md").read_text()


def test_twin_variants_sharing_a_trial_key_are_not_repeats(tmp_path):
    plus, minus = runs("gcfa", [1000.0] * 4), runs("gcfa", [1000.0] * 4)
    plus["axis.variant"], minus["axis.variant"] = "+m", "-m"
    base = runs("cpfa", [2000.0] * 4).assign(**{"axis.variant": "cpfa"})
    table, out, _ = report(write(tmp_path / "v.parquet", base, plus, minus), tmp_path / "rep", make_plots=False)
    assert table["n"].tolist() == [4, 4, 4]
    assert "more than once" not in (out / "report.md").read_text()


@pytest.mark.parametrize("who", ["gcfa", "cpfa"])
def test_a_group_in_which_nothing_finished_is_not_compared(tmp_path, who):
    t = [2000.0, 2500.0, 3000.0]
    frames = {"cpfa": runs("cpfa", t), "gcfa": runs("gcfa", t)}
    frames[who] = runs(who, [None, None, None])
    table, out, _ = report(write(tmp_path / "c.parquet", *frames.values()), tmp_path / "rep", make_plots=False)
    md = (out / "report.md").read_text()
    row = table.set_index("algorithm").loc[who]
    assert row["finished"] == 0
    assert np.isnan(table.set_index("algorithm").loc["gcfa"].get("ratio", np.nan))
    assert f"| {who} | 3 | 3 | {NONE_FINISHED} |" in md
    assert "nan" not in md and "1.00 [1.00-1.00]" not in md
