"""World hooks and measures over time: a hook sees the world at its one point of the tick,
changes resources only as asked, ends the trial, records its measures, draws from its
own stream, and fails in one line; the samples come from the world's clock, and a
sweep's are a table keyed by its trials and drawn over time."""

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from experiments import measures
from experiments.engine import Trial, run_trial
from experiments.report import report
from experiments.sweep import run_sweep
from experiments.sweep_file import load_sweep
from forage.cli import main
from protocol.scenario import Scenario, ScenarioError, load_scenario

ROOT = Path(__file__).parent.parent
PATCH = ROOT / "examples" / "worlds" / "moving_patch.toml"
SMALL = Scenario(algorithm="cpfa", robots=6, arena_m=8.0, resources=12, seed=4, time_limit_s=400.0)


def hooked(cls: str, sc: Scenario = SMALL, **params) -> Scenario:
    return sc.with_overrides(**{"world.hook": f"test_world_hooks:{cls}", **{f"hook.{k}": v for k, v in params.items()}})


class Draws:
    """Draws from its own stream at every tick and changes nothing."""

    def __init__(self, setup):
        self.rng = setup.rng

    def tick(self, state):
        state.measure("draw", float(self.rng.random()))


class Raises:
    def __init__(self, setup):
        pass

    def tick(self, state):
        if state.tick == 40:
            raise ValueError("the hook's own bug")


class Asks:
    """Asks at tick 10 what its parameter says."""

    from forage_api import Param

    PARAMS = (Param("ask", "end", "what to ask", choices=("end", "bad-remove", "bad-add", "nan", "take-all")),)

    def __init__(self, setup):
        self.ask = setup.params.ask

    def tick(self, state):
        if state.tick != 10:
            return
        if self.ask == "end":
            state.end("enough seen")
        elif self.ask == "bad-remove":
            state.remove(999)
        elif self.ask == "bad-add":
            state.add(100.0, 0.0)
        elif self.ask == "nan":
            state.measure("x", float("nan"))
        else:  # take every resource out, then put one back: the slots bound what is added
            for slot in state.slots.tolist():
                state.remove(slot)
            for _ in range(len(state.slots) + 3):
                state.add(1.0, 1.0)


def test_a_hook_that_only_draws_from_its_own_stream_changes_nothing_else():
    plain = run_trial(SMALL)
    got = run_trial(hooked("Draws"))
    same = {k: v for k, v in got.items() if k in plain and k not in ("wall_s", "scenario_hash", "overrides")}
    assert same == {k: plain[k] for k in same} and len(same) > 20
    assert got["hook"] == "test_world_hooks:Draws" and 0 <= got["hook_measures"]["draw"] < 1
    assert got == {**run_trial(hooked("Draws")), "wall_s": got["wall_s"]}  # deterministic


def test_a_hook_that_raises_is_one_line_and_ends_the_trial_there(capsys):
    record = run_trial(hooked("Raises"))
    assert record["world_fault"] == {
        "hook": "test_world_hooks:Raises",
        "tick": 40,
        "cause": record["world_fault"]["cause"],
    }
    assert record["sim_steps"] == 40 and "ValueError: the hook's own bug" in record["ended_by"]
    assert main(["sim", "--set", "world.hook=test_world_hooks:Raises", "--robots", "4", "--arena", "6"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    said = "world hook 'test_world_hooks:Raises' failed at tick 40: tick() raised ValueError: the hook's own bug"
    assert err == [f"forage sim: {said}"]


@pytest.mark.parametrize(
    "ask, says",
    [
        ("bad-remove", "remove(999): no resource out in that slot"),
        ("bad-add", "add(100.0, 0.0): outside the forage range or in an obstacle"),
        ("nan", "measure 'x' is nan, not a finite number"),
    ],
)
def test_what_cannot_be_asked_is_the_hook_s_fault(ask, says):
    record = run_trial(hooked("Asks", ask=ask))
    assert record["world_fault"]["tick"] == 10 and record["world_fault"]["cause"] == says


def test_a_hook_ends_the_trial_and_moves_resources_within_the_slots():
    ended = run_trial(hooked("Asks", ask="end"))
    assert ended["ended_by"] == "world hook: enough seen" and ended["sim_steps"] == 10 and ended["world_fault"] is None
    trial = Trial(hooked("Asks", ask="take-all"))
    while not trial.finished:
        trial.tick()
        assert trial.world.resources_conserved()
    record = trial.record(0.0)
    out_at_10 = record["hook_removed"]
    assert out_at_10 > 5 and record["hook_added"] == out_at_10 and record["hook_adds_refused"] == 3
    assert trial.world.resources[trial.world.in_arena].size <= SMALL.resources


def test_unknown_hooks_and_stray_hook_parameters_are_refused_at_the_door():
    with pytest.raises(ScenarioError, match="world.hook 'nowhere:Hook': import failed"):
        Trial(SMALL.with_overrides(**{"world.hook": "nowhere:Hook"}))
    with pytest.raises(ScenarioError, match="hook.every_s: no world.hook is named to take it"):
        Trial(SMALL.with_overrides(**{"hook.every_s": 3.0}))
    with pytest.raises(ScenarioError, match="hook.nope"):
        Trial(hooked("Asks", nope=1))


def test_the_moving_patch_moves_and_its_measures_are_sampled_on_the_world_s_clock():
    sc = load_scenario(PATCH).replace(time_limit_s=900.0)
    record = run_trial(sc)
    rows = record["series"]
    assert [r["time_s"] for r in rows] == [30.0 * k for k in range(31)]
    xs = [r["hook.patch_x"] for r in rows[1:]]
    assert len(set(xs)) == 4  # moved at 0, 300, 600 and 900 s
    assert all(a <= b for a, b in zip([r["coverage"] for r in rows], [r["coverage"] for r in rows[1:]]))
    assert all(r["out"] + r["carrying"] + r["delivered"] >= 0 and r["alive"] == 16 for r in rows)
    assert sum(v for k, v in rows[-1].items() if k.startswith("state.")) == 16
    assert record["hook_removed"] > 0 and record["hook_added"] == record["hook_removed"]


def test_forage_sim_writes_the_series_and_refuses_it_without_samples(tmp_path, capsys):
    out = tmp_path / "s.parquet"
    assert main(["sim", "--robots", "4", "--arena", "6", "--set", "world.sample_s=20", "--series", str(out)]) == 0
    frame = measures.read(out)
    gaps = np.diff(frame["time_s"])
    assert frame["time_s"].iloc[0] == 0.0 and (gaps[:-1] == 20.0).all() and 0 < gaps[-1] <= 20.0  # and its end
    told = [d for text in frame["deliveries"] for d in json.loads(text)]  # each delivery once, in order
    assert len(told) == frame["delivered"].iloc[-1] and [d[0] for d in told] == sorted(d[0] for d in told)
    assert main(["sim", "--robots", "4", "--series", str(tmp_path / "t.parquet")]) == 2
    assert "--series: the scenario takes no samples; set world.sample_s" in capsys.readouterr().err


SWEEP = """
name = "over-time"
seeds = 3
base_seed = 11
[base]
robots = 4
arena_m = 6.0
resources = 8
time_limit_s = 300.0
[base.params.world]
sample_s = 25.0
respawn = "in_place"
[axes]
algorithm = ["cpfa", "gcfa"]
"""


@pytest.mark.slow
def test_a_sweep_s_series_join_its_rows_and_are_drawn_over_time_for_two_groups(tmp_path, capsys):
    path = tmp_path / "over.toml"
    path.write_text(SWEEP)
    results = tmp_path / "over.parquet"
    frame = run_sweep(load_sweep(path), results, workers=1)
    series = measures.of_sweep(frame)
    assert set(series["trial_key"]) == set(frame["trial_key"]) and len(series) == 6 * 13
    joined = series.merge(frame[["trial_key", "collected"]], on="trial_key")
    last = joined[joined["time_s"] == 300.0]
    assert (last["delivered"] == last["collected"]).all()  # a trial's last sample is its record's
    assert main(["report", str(results), "--over-time", "delivered", "--out-dir", str(tmp_path / "rep")]) == 0
    png = tmp_path / "rep" / "over_time_delivered.png"
    assert len(np.unique(np.asarray(Image.open(png).convert("L")))) > 20
    assert main(["series", str(results), "--out", str(tmp_path / "long.parquet")]) == 0
    assert json.loads(frame["series"].iloc[0])[0]["time_s"] == 0.0
    assert len(measures.read(tmp_path / "long.parquet")) == len(series)
    table, _, _ = report(results)  # respawning: reported as rates
    assert "per_robot" in table


def test_the_samples_show_the_faults_in_force():
    faults = {"faults.server_down_at_s": 100.0, "faults.server_down_s": 200.0, "faults.crash_robots": 2}
    faults.update({"faults.crash_at_s": 150.0})
    rows = run_trial(SMALL.with_overrides(**{"world.sample_s": 50.0, **faults}))["series"]
    assert [r["server_down"] for r in rows[:8]] == [0, 0, 1, 1, 1, 1, 0, 0]  # [100, 300) s
    assert [r["alive"] for r in rows[:5]] == [6, 6, 6, 6, 4]  # the crash at the end of the 150 s tick
