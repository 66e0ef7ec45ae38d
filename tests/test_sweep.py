import json
import re
import signal
import subprocess
import sys
import time
import warnings

import numpy as np
import pandas as pd
import pytest

from experiments.report import report, summarise
from experiments.sweep import run_sweep
from experiments.sweep_file import derive_seed, load_sweep
from protocol.scenario import ScenarioError

TINY = """
name = "tiny"
seeds = 3
base_seed = 5
[base]
robots = 4
arena_m = 6.0
resources = 4
time_limit_s = 200.0
[axes]
algorithm = ["cpfa", "gcfa"]
distribution = ["random", "powerlaw"]
"""


@pytest.fixture
def tiny(tmp_path):
    f = tmp_path / "tiny.toml"
    f.write_text(TINY)
    return f


def test_seeds_pair_algorithms_and_depend_on_the_other_coordinates():
    a = derive_seed(1, (("algorithm", "cpfa"), ("resources", 16)), 0)
    b = derive_seed(1, (("algorithm", "gcfa"), ("resources", 16)), 0)
    assert a == b
    assert a != derive_seed(1, (("algorithm", "cpfa"), ("resources", 32)), 0)
    assert a != derive_seed(1, (("algorithm", "cpfa"), ("resources", 16)), 1)
    assert a != derive_seed(2, (("algorithm", "cpfa"), ("resources", 16)), 0)
    assert 0 <= a < 2**63


def test_sweep_trials_cover_the_product_with_paired_layouts(tiny):
    sweep = load_sweep(tiny)
    trials = sweep.trials()
    assert len(trials) == 2 * 2 * 3
    by = {}
    for t in trials:
        coords = dict(t.coords)
        by.setdefault((coords["distribution"], t.index), set()).add(t.scenario.seed)
    assert all(len(seeds) == 1 for seeds in by.values())  # same seed for both algorithms
    assert len({t.key for t in trials}) == len(trials)


def test_bad_sweep_values_are_refused(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('[axes]\nresources = [16, "lots"]\n')
    with pytest.raises(ValueError, match="resources"):
        load_sweep(f)


@pytest.mark.slow
def test_a_finished_sweep_does_no_work_on_rerun_and_takes_no_other_scenario_or_tree(tiny, tmp_path):
    out = tmp_path / "r.parquet"
    first = run_sweep(load_sweep(tiny), out, workers=1)
    assert len(first) == 12 and first["trial_key"].is_unique
    seen = []
    again = run_sweep(load_sweep(tiny), out, workers=1, progress=lambda d, t: seen.append(t))
    assert seen == [0] and len(again) == 12
    # a changed parameter is another scenario: not into this file, and nothing stale is reused
    f2 = tmp_path / "tiny2.toml"
    f2.write_text(TINY.replace("time_limit_s = 200.0", 'time_limit_s = 200.0\n[base.params]\n"search.arrival_m" = 0.1'))
    with pytest.raises(ScenarioError, match=r"another scenario \(search.arrival_m: 0.1 against 'unset'\)"):
        run_sweep(load_sweep(f2), out, workers=1)
    assert not {t.key for t in load_sweep(f2).trials()} & {t.key for t in load_sweep(tiny).trials()}
    # rows of another commit: resuming would mix two trees in one file, so it is refused
    other = first.assign(git_commit="0" * 40)
    other.iloc[6:].to_parquet(out, index=False)
    before = out.read_bytes()
    with pytest.raises(ScenarioError, match=r"holds runs of git_commit 0{40}, and this tree is .*git worktree add"):
        run_sweep(load_sweep(tiny), out, workers=1)
    assert out.read_bytes() == before
    # this commit with other uncommitted changes is another tree too
    first.assign(git_diff="0" * 16).iloc[6:].to_parquet(out, index=False)
    with pytest.raises(ScenarioError, match=r"holds runs of git_diff 0{16}, .*same uncommitted changes"):
        run_sweep(load_sweep(tiny), out, workers=1)


def rows_so_far(out) -> int:
    """The rows a running sweep has written. A read that overlaps the sweep's replace of
    the file can fail (CI saw pyarrow's "Couldn't deserialize thrift" once); the file
    itself is whole, written beside and moved into place, so such a look is tried again."""
    try:
        return len(pd.read_parquet(out)) if out.exists() else 0
    except OSError:
        return 0


@pytest.mark.slow
def test_killed_half_way_and_rerun_gives_every_row_once(tiny, tmp_path, root):
    out = tmp_path / "k.parquet"
    cmd = [
        sys.executable,
        "-m",
        "forage",
        "sweep",
        str(tiny),
        "--out",
        str(out),
        "--workers",
        "1",
        "--flush-s",
        "0",
    ]
    proc = subprocess.Popen(cmd, cwd=root, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if rows_so_far(out) >= 3:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    partial = len(pd.read_parquet(out))
    assert 3 <= partial < 12
    subprocess.run(cmd, cwd=root, check=True, capture_output=True, timeout=300)
    rows = pd.read_parquet(out)
    expected = {t.key for t in load_sweep(tiny).trials()}
    assert len(rows) == 12 and set(rows["trial_key"]) == expected


@pytest.mark.slow
def test_ctrl_c_keeps_the_finished_trials_says_how_many_and_a_finished_rerun_says_nothing_ran(tiny, tmp_path, root):
    out = tmp_path / "i.parquet"
    cmd = [sys.executable, "-m", "forage", "sweep", str(tiny), "--out", str(out), "--workers", "1", "--flush-s", "0"]
    # started with SIGINT ignored, as a shell's background job is: the sweep still stops on it
    ignoring = lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)  # noqa: E731
    proc = subprocess.Popen(
        cmd, cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=ignoring
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and rows_so_far(out) < 2:
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    kept = len(pd.read_parquet(out))
    assert proc.returncode == 130
    assert f"forage sweep: interrupted: {kept} of 12 trials kept in {out}; run it again to go on" in err
    assert 2 <= kept < 12 and "Traceback" not in err
    subprocess.run(cmd, cwd=root, check=True, capture_output=True, timeout=300)
    again = subprocess.run(cmd, cwd=root, check=True, capture_output=True, text=True, timeout=120)
    assert f"12 rows in {out} (every trial was there already: nothing to run)" in again.stdout
    assert "0/0" not in again.stdout


@pytest.mark.parametrize("kind", ["markdown", "truncated", "other parquet"])
def test_an_out_file_that_is_not_results_is_refused_in_one_line_and_left_as_it_was(tiny, tmp_path, capsys, kind):
    from forage.cli import main

    out = tmp_path / "out.parquet"
    if kind == "markdown":
        out = tmp_path / "README.md"
        out.write_text("# notes\n")
    elif kind == "truncated":
        pd.DataFrame({"trial_key": ["a:1"] * 50, "x": range(50)}).to_parquet(out)
        out.write_bytes(out.read_bytes()[:-40])
    else:
        pd.DataFrame({"a": [1, 2]}).to_parquet(out)
    before = out.read_bytes()
    assert main(["sweep", str(tiny), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    says = "a Parquet file, but not a results file" if kind == "other parquet" else "not a whole Parquet file"
    assert f"forage: {out}: {says}" in err
    assert out.read_bytes() == before


def synthetic(tmp_path):
    rows = []
    rng = np.random.default_rng(0)
    for seed in range(20):
        for alg, scale in (("cpfa", 1000.0), ("gcfa", 700.0)):
            total = scale + rng.normal(0, 20)
            censored = alg == "cpfa" and seed == 0
            times = list(np.linspace(total / 10, total, 10))
            rows.append(
                {
                    "algorithm": alg,
                    "seed": seed,
                    "sweep": "synthetic",
                    "axis.algorithm": alg,
                    "axis.distribution": "random",
                    "distribution": "random",
                    "resources": 48,
                    "arena_m": 14.0,
                    "completion_time_s": None if censored else total,
                    "time_limit_s": 20000.0,
                    "censored": censored,
                    "fraction_times_s": times[:9] + [None] if censored else times,
                    "oracle_s": 100.0,
                    "final_visits": [1] * 196,
                }
            )
    path = tmp_path / "synthetic.parquet"
    pd.DataFrame(rows).to_parquet(path)
    return path


def test_report_on_a_synthetic_results_file(tmp_path):
    path = synthetic(tmp_path)
    table, out, made = report(path, tmp_path / "rep")
    cpfa = table[table["algorithm"] == "cpfa"].iloc[0]
    gcfa = table[table["algorithm"] == "gcfa"].iloc[0]
    assert cpfa["censored"] == 1 and cpfa["n"] == 20  # counted, never dropped
    assert cpfa["median_s"] == pytest.approx(1000, abs=30)
    assert gcfa["ratio"] == pytest.approx(0.7, abs=0.03)
    assert gcfa["ratio_lo"] <= gcfa["ratio"] <= gcfa["ratio_hi"]
    assert gcfa["p_holm"] < 1e-5 and gcfa["a12"] < 0.05
    assert gcfa["oracle_x"] == pytest.approx(7.0, abs=0.3)
    assert gcfa["i90_100_s"] == pytest.approx(70, abs=5)
    md = (out / "report.md").read_text()
    assert "| random | gcfa | 20 | 0 |" in md
    assert any(p.name.startswith("intervals_") for p in made)
    assert json.loads((out / "summary.json").read_text())


@pytest.mark.slow
def test_ci_smoke_sweep_runs_end_to_end(root, tmp_path):
    out = tmp_path / "smoke.parquet"
    frame = run_sweep(load_sweep(root / "experiments" / "paper" / "smoke.toml"), out, workers=2)
    assert len(frame) == 6 and frame["trial_key"].is_unique
    assert frame["collected"].eq(frame["resources"]).all()
    table = summarise(frame.assign(completion=frame["completion_time_s"]))
    assert set(table["algorithm"]) == {"cpfa", "gcfa"}


@pytest.mark.slow
def test_a_sweep_runs_on_a_dask_cluster_with_the_same_rows(tiny, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    local = run_sweep(load_sweep(tiny), tmp_path / "local.parquet", workers=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        remote = run_sweep(load_sweep(tiny), tmp_path / "dask.parquet", dask=cluster.scheduler_address)
    cols = ["trial_key", "completion_time_s", "distance_m", "collected"]
    a = local[cols].sort_values("trial_key").reset_index(drop=True)
    b = remote[cols].sort_values("trial_key").reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b)  # a trial gives the same row wherever it runs


@pytest.mark.distributed
def test_a_sweep_with_the_distributed_harness(tmp_path):
    f = tmp_path / "dist.toml"
    f.write_text(
        'name = "dist"\nseeds = 1\nbase_seed = 4\n[base]\nrobots = 3\narena_m = 6.0\n'
        'resources = 3\ntime_limit_s = 300.0\n[axes]\nalgorithm = ["cpfa", "gcfa"]\n'
    )
    rows = run_sweep(load_sweep(f), tmp_path / "d.parquet", workers=1, harness="distributed")
    assert len(rows) == 2 and set(rows["harness"]) == {"distributed-lockstep"}
    inproc = run_sweep(load_sweep(f), tmp_path / "i.parquet", workers=1)
    cols = ["trial_key", "collected", "distance_m", "sim_steps"]
    a = rows[cols].sort_values("trial_key").reset_index(drop=True)
    b = inproc[cols].sort_values("trial_key").reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b)


def test_a_distributed_record_s_life_events_and_audit_fit_a_parquet_row(tmp_path):
    from experiments.sweep import flat_row, read_rows, write_rows
    from experiments.sweep_file import Trial
    from protocol.scenario import Scenario

    sc = Scenario(robots=2, seed=3)
    record = {"algorithm": "cpfa", "seed": 3, "overrides": {}, "counters": {"deaths": 1}}
    record["lives"] = [[160, "died", 1], [960, "revive", 1]]
    # empty maps and lists are no Parquet struct either
    record["audit"] = {"ok": True, "excess_visits": {}, "lost_visits": {}, "unverified_boots": [[1, 7]]}
    write_rows(tmp_path / "r.parquet", pd.DataFrame([flat_row(Trial((), 0, sc), record, "s")]))
    row = read_rows(tmp_path / "r.parquet").iloc[0]
    assert json.loads(row["lives"]) == record["lives"] and json.loads(row["audit"]) == record["audit"]


def test_paired_axes_share_layouts(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text(
        'seeds = 2\npaired = ["algorithm", "faults.uploads_loss"]\n[axes]\n'
        'algorithm = ["cpfa", "gcfa"]\n"faults.uploads_loss" = [0.0, 0.5]\n'
    )
    trials = load_sweep(f).trials()
    assert len(trials) == 8 and len({t.scenario.seed for t in trials}) == 2
    f.write_text('seeds = 2\npaired = ["nope"]\n[axes]\nalgorithm = ["cpfa"]\n')
    with pytest.raises(ValueError, match="paired"):
        load_sweep(f)


VARIANTS = """
name = "v"
seeds = 2
[base]
robots = 4
arena_m = 6.0
resources = 4
time_limit_s = 3000.0
[axes]
distribution = ["random", "clustered"]
variant = ["cpfa", "gcfa", "plus", "plus-sweep"]
[variants]
cpfa = {algorithm = "cpfa"}
gcfa = {algorithm = "gcfa"}
plus = {algorithm = "gcfa_plus"}
plus-sweep = {algorithm = "gcfa_plus", "plus.sweep" = false}
"""


@pytest.mark.slow
def test_variants_are_paired_named_coordinate_sets_and_reports_compare_them(tmp_path):
    f = tmp_path / "v.toml"
    f.write_text(VARIANTS)
    sweep = load_sweep(f)
    trials = sweep.trials()
    assert len(trials) == 2 * 2 * 4
    by = {(dict(t.coords)["variant"], dict(t.coords)["distribution"], t.index): t.scenario for t in trials}
    assert by[("plus-sweep", "random", 0)].algorithm == "gcfa_plus"
    assert dict(by[("plus-sweep", "random", 0)].overrides) == {"plus.sweep": False}
    assert len({by[(v, "random", 0)].seed for v in ("cpfa", "gcfa", "plus", "plus-sweep")}) == 1
    assert by[("cpfa", "random", 0)].seed != by[("cpfa", "clustered", 0)].seed
    frame = run_sweep(sweep, tmp_path / "v.parquet", workers=1)
    table, out, _ = report(tmp_path / "v.parquet", tmp_path / "rep", make_plots=False)
    assert list(table["algorithm"][:4]) == ["cpfa", "gcfa", "plus", "plus-sweep"]  # file order
    plus = table[table["algorithm"] == "plus"].iloc[0]
    assert plus["pairs"] == 2 and not np.isnan(plus["ratio"]) and not np.isnan(plus["ratio_ref"])
    assert "vs GCFA" in (out / "report.md").read_text()
    assert set(frame["algorithm"]) == {"cpfa", "gcfa", "gcfa_plus"}
    f.write_text(VARIANTS.replace('"plus-sweep"]', '"nope"]'))
    with pytest.raises(ValueError, match="nope"):
        load_sweep(f)


@pytest.mark.slow
def test_a_rerun_restores_a_variant_that_is_the_same_scenario_as_another(tmp_path):
    # an ablation's "-m" can be exactly a "+m"; a sweep stopped between the two must
    # still give each its row on the rerun
    f = tmp_path / "twins.toml"
    f.write_text(
        VARIANTS.replace("seeds = 2", "seeds = 1")
        .replace('"plus-sweep"]', '"twin"]')
        .replace('plus-sweep = {algorithm = "gcfa_plus", "plus.sweep" = false}', 'twin = {algorithm = "gcfa"}')
    )
    out = tmp_path / "t.parquet"
    first = run_sweep(load_sweep(f), out, workers=1)
    assert len(first) == 2 * 4
    twins = first[first["axis.variant"] == "twin"]
    gcfa = first[first["axis.variant"] == "gcfa"]
    assert set(twins["trial_key"]) == set(gcfa["trial_key"])  # the very same trials
    walls = first.groupby("trial_key")["wall_s"].nunique()
    assert walls[list(twins["trial_key"])].eq(1).all()  # each run once, for both rows
    first.drop(twins.index[:1]).to_parquet(out, index=False)  # stopped before the last one
    again = run_sweep(load_sweep(f), out, workers=1)
    assert len(again) == 8 and len(again[again["axis.variant"] == "twin"]) == 2


@pytest.mark.parametrize(
    "text, says",
    [
        (
            "base_sed = 99\n",
            "base_sed: unknown key (known: axes, base, base_seed, layouts, name, paired, seeds, variants)",
        ),
        ("bogus = 1\n", "bogus: unknown key"),
        ('seeds = "ten"\n', "seeds: expected a whole number, got 'ten'"),
        ("seeds = 0\n", "seeds: expected a positive whole number, got 0"),
        ("[base]\nbogus = 1\n", "bogus: unknown scenario field"),
        ('[axes]\nalgorithm = ["cpfa", "foo"]\n', "algorithm 'foo': no such controller"),
        ('[axes]\n"search.arrival_m" = [0.05, 7]\n', "search.arrival_m: 7.0 is outside"),
    ],
)
def test_a_sweep_file_with_a_typo_is_one_line_naming_the_file_before_any_trial(tmp_path, text, says):
    f = tmp_path / "typo.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError) as err:
        load_sweep(f)
    line = str(err.value)
    assert line.startswith(f"sweep file {f}: ") and says in line and "\n" not in line, line


LIKE = """
name = "like"
seeds = 2
base_seed = 5
[base]
robots = {robots}
arena_m = 6.0
resources = 3
time_limit_s = 300.0
[axes]
algorithm = ["cpfa", "gcfa"]
"""


@pytest.mark.slow
def test_a_report_never_pools_runs_of_different_scenarios_and_a_sweep_will_not_mix_them(tmp_path):
    files = {}
    for robots in (2, 3):
        f = tmp_path / f"like{robots}.toml"
        f.write_text(LIKE.format(robots=robots))
        files[robots] = f
        run_sweep(load_sweep(f), tmp_path / f"r{robots}.parquet", workers=2)
    # an edited [base] into the same file: refused, the file as it was
    before = (tmp_path / "r2.parquet").read_bytes()
    with pytest.raises(ScenarioError, match=r"holds runs of another scenario \(robots: 3 against 2\).*--out"):
        run_sweep(load_sweep(files[3]), tmp_path / "r2.parquet", workers=1)
    assert (tmp_path / "r2.parquet").read_bytes() == before
    # two files of different scenarios on one command line: a table each, and a line saying so
    with warnings.catch_warnings():  # trials that never reached a tenth: NaN, and no numpy warning
        warnings.simplefilter("error", RuntimeWarning)
        table, out, _ = report([tmp_path / "r2.parquet", tmp_path / "r3.parquet"], tmp_path / "rep", make_plots=False)
    text = (out / "report.md").read_text()
    assert "These runs hold 2 different scenarios" in text
    assert "## like: robots = 2" in text and "## like: robots = 3" in text
    assert set(table["base"]) == {"robots = 2", "robots = 3"} and set(table["n"]) == {2}
    # one scenario's runs: one table, as before
    table, out, _ = report([tmp_path / "r2.parquet"], tmp_path / "one", make_plots=False)
    assert "base" not in table and "different scenarios" not in (out / "report.md").read_text()


FAILS_LATE = """
import forage_api as api
from robot_agent.cpfa import CpfaBrain


class FailsLate(CpfaBrain):
    def step(self, obs):
        if self.robot_id == 1 and obs.tick > 400 and self.scenario.seed % 2:
            raise RuntimeError("the plugin broke")
        return super().step(obs)
"""


@pytest.mark.slow
def test_a_trial_that_fails_at_run_time_is_a_row_with_its_error_and_the_rest_are_kept(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "fails_late.py").write_text(FAILS_LATE)
    f = tmp_path / "s.toml"
    text = LIKE.format(robots=2).replace('["cpfa", "gcfa"]', '["cpfa", "fails_late:FailsLate"]')
    f.write_text(text.replace("seeds = 2", "seeds = 4"))
    rows = run_sweep(load_sweep(f), tmp_path / "r.parquet", workers=2)
    failed = rows[rows["error"].notna()]
    assert len(rows) == 8 and 0 < len(failed) < 4
    said = r"robot 1's brain failed at tick \d+: raised: RuntimeError: the plugin broke"
    assert all(re.fullmatch(said, e) for e in failed["error"]), set(failed["error"])
    assert rows.loc[rows["error"].isna(), "sim_steps"].gt(0).all()  # the finished ones, kept
    table, out, _ = report(tmp_path / "r.parquet", tmp_path / "rep", make_plots=False)
    assert f"({len(failed)} failed trials left out" in (out / "report.md").read_text()
    seen = []  # a rerun retries the failed ones only
    run_sweep(load_sweep(f), tmp_path / "r.parquet", workers=1, progress=lambda d, t: seen.append(t))
    assert seen[0] == len(failed)
