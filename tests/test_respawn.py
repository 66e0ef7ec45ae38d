"""Resources that come back (world.respawn): a trial runs its time, every resource is
accounted for at every tick, each mode puts them where it says, their stream leaves the
others' draws alone, and a sweep of them is reported as rates with their statistics."""

import numpy as np
import pytest

from experiments.engine import Trial, run_trial
from experiments.report import report
from experiments.sweep import run_sweep
from experiments.sweep_file import load_sweep
from protocol.obstacles import Obstacles
from protocol.scenario import Scenario, ScenarioError
from world import distributions

SMALL = Scenario(algorithm="cpfa", robots=6, arena_m=8.0, resources=12, seed=4, time_limit_s=600.0)


def respawning(mode: str, sc: Scenario = SMALL, **params) -> Scenario:
    return sc.with_overrides(**{"world.respawn": mode, **{f"world.{k}": v for k, v in params.items()}})


def run(sc: Scenario, each_tick=None) -> Trial:
    trial = Trial(sc)
    while not trial.finished:
        trial.tick()
        assert trial.world.resources_conserved(), trial.world.tick
        if each_tick is not None:
            each_tick(trial)
    return trial


@pytest.mark.parametrize("mode", ["in_place", "random", "distribution", "poisson"])
def test_a_trial_runs_its_time_and_is_measured_as_a_rate(mode):
    record = run(respawning(mode, arrivals_per_min=6.0)).record(0.0)
    assert record["sim_time_s"] == SMALL.time_limit_s and record["collected"] > SMALL.resources
    assert record["completion_time_s"] is None and record["censored"] is False and record["respawn"] == mode
    assert record["deliveries_per_min"] == pytest.approx(record["collected"] / 10.0, abs=1e-6)
    assert record["deliveries_per_min_per_robot"] == pytest.approx(record["deliveries_per_min"] / 6, abs=1e-6)
    assert record["respawned"] > 0


def test_in_place_brings_each_back_where_it_first_lay_after_the_delay():
    sc = respawning("in_place", respawn_delay_s=20.0)
    delay = round(20.0 / sc.params.world.tick_s)
    gone: dict[int, int] = {}  # slot -> tick delivered

    def watch(trial):
        w = trial.world
        for k in np.flatnonzero(~w.in_arena & ~np.isin(np.arange(len(w.resources)), w.carrying)):
            gone.setdefault(int(k), w.tick)
        for k in [k for k, t in gone.items() if w.in_arena[k]]:
            assert w.tick - gone.pop(k) == delay and w.resources[k] == w._layout[k]

    trial = run(sc, watch)
    assert trial.world.respawn.came_back > 5


def test_random_places_keep_clear_of_nest_obstacles_and_each_other():
    sc = respawning("random", sc=SMALL.replace(obstacles=[{"box": [1.5, -4.0, 1.7, 2.0]}]))
    shapes = Obstacles(sc.obstacles)

    def watch(trial):
        w = trial.world
        out = w.resources[w.in_arena]
        assert shapes.clear(out, distributions.MIN_SPACING_M).all()
        assert (np.abs(out) >= distributions.NEST_CLEARANCE_M).all()

    assert run(sc, watch).world.respawn.came_back > 5


def test_distribution_brings_each_cluster_back_whole_by_its_rule_after_its_last_delivery():
    sc = respawning("distribution", respawn_delay_s=20.0).replace(distribution="clustered", time_limit_s=1800.0)
    sc = sc.replace(obstacles=[{"box": [1.5, -4.0, 1.7, 2.0]}])
    delay = round(20.0 / sc.params.world.tick_s)
    shapes, sizes = distributions.clusters("clustered", sc.resources)
    assert sizes == [3, 3, 3, 3] and shapes == [(2, 2)] * 4
    last: dict[int, int] = {}  # cluster -> tick its last resource was delivered
    comebacks = []

    def watch(trial):
        w = trial.world
        for c in range(4):
            slots = range(3 * c, 3 * c + 3)
            gone = [k for k in slots if not w.in_arena[k] and k not in w.carrying]
            if len(gone) == 3:
                last.setdefault(c, w.tick)
            elif c in last:  # back: all three at once, the delay after the last delivery
                assert not gone and w.tick - last.pop(c) == delay
                z = w.resources[list(slots)]
                lattice = (z - z[0]) / distributions.CLUSTER_SPACING_M  # 2 to a row, from the corner
                assert np.allclose(lattice, [0, 1, 1j])
                assert Obstacles(sc.obstacles).clear(z, distributions.MIN_SPACING_M).all()
                assert (np.abs(z) >= distributions.NEST_CLEARANCE_M).all()
                comebacks.append(c)

    trial = run(sc, watch)
    assert len(comebacks) >= 2 and trial.world.respawn.came_back == 3 * len(comebacks)


def test_distribution_on_random_layouts_is_random_respawn():
    random, by_rule = (run_trial(respawning(mode, respawn_delay_s=5.0)) for mode in ("random", "distribution"))
    named = {"wall_s", "respawn", "overrides", "scenario_hash"}  # what names the scenario, not what it did
    assert by_rule["respawned"] > 5
    assert {k: v for k, v in by_rule.items() if k not in named} == {k: v for k, v in random.items() if k not in named}


def test_distribution_respawn_refuses_layouts_it_has_no_rule_for():
    with pytest.raises(
        ScenarioError, match=r"^world.respawn: distribution .*a replayed layout \(world.layout\) has none$"
    ):
        respawning("distribution", layout=";".join(f"{(k - 6) / 2} 2.0" for k in range(12)))
    with pytest.raises(ScenarioError, match="world.placement = cpfa_argos has none"):
        respawning("distribution", placement="cpfa_argos")


def test_poisson_arrivals_keep_at_most_the_slots_out_and_count_those_that_found_none():
    sc = respawning("poisson", arrivals_per_min=30.0).replace(time_limit_s=900.0)
    trial = run(sc, lambda t: None)
    r = trial.world.respawn
    arrivals = r.came_back + r.dropped  # an expected 450 in 15 minutes
    assert 450 - 5 * 450**0.5 < arrivals < 450 + 5 * 450**0.5
    assert r.dropped > 0  # more arrive than are taken: the free slots run out


@pytest.mark.slow
def test_respawn_has_a_stream_of_its_own_and_the_run_is_the_same_until_the_first_comes_back():
    plain = run_trial(SMALL.replace(time_limit_s=900.0))
    sc = respawning("in_place", respawn_delay_s=300.0).replace(time_limit_s=900.0)
    back = run_trial(sc)
    first = plain["collection_times_s"][0] + 300.0  # nothing differs before a resource is back
    before = [t for t in plain["collection_times_s"] if t < first]
    assert len(before) > 2 and back["collection_times_s"][: len(before)] == before
    assert back == {**run_trial(sc), "wall_s": back["wall_s"]}  # and it is deterministic


def test_respawn_values_are_checked():
    with pytest.raises(ScenarioError, match="world.respawn: 'sometimes' is not one of none, in_place"):
        respawning("sometimes")
    with pytest.raises(ScenarioError, match=r"world.respawn_delay_s: -1.0 is outside"):
        respawning("in_place", respawn_delay_s=-1.0)


SWEEP = """
name = "respawning"
seeds = 4
base_seed = 7
[base]
robots = 4
arena_m = 6.0
resources = 6
time_limit_s = 300.0
[base.params.world]
respawn = "random"
[axes]
algorithm = ["cpfa", "gcfa"]
"""


@pytest.mark.slow
def test_a_sweep_of_a_respawn_scenario_is_reported_as_rates_with_their_statistics(tmp_path):
    path = tmp_path / "rates.toml"
    path.write_text(SWEEP)
    frame = run_sweep(load_sweep(path), tmp_path / "rates.parquet", workers=1)
    assert len(frame) == 8 and frame["deliveries_per_min"].gt(0).all()
    table, out, _ = report(tmp_path / "rates.parquet")
    gcfa = table.set_index("algorithm").loc["gcfa"]
    cpfa = frame[frame["algorithm"] == "cpfa"].set_index("seed")["deliveries_per_min"]
    mine = frame[frame["algorithm"] == "gcfa"].set_index("seed")["deliveries_per_min"]
    assert gcfa["ratio"] == pytest.approx(mine.median() / cpfa.median())
    assert gcfa["ratio_lo"] <= gcfa["ratio"] <= gcfa["ratio_hi"] and 0 <= gcfa["p_holm"] <= 1
    text = (out / "report.md").read_text()
    assert "deliveries/min" in text and f"{gcfa['ratio']:.2f} [{gcfa['ratio_lo']:.2f}-{gcfa['ratio_hi']:.2f}]" in text


def test_the_dashboard_shows_a_respawning_run_s_rate_and_its_clock():
    import io

    from rich.console import Console

    from dashboard.render import render_progress
    from dashboard.state import DashState

    state = DashState(scenario=respawning("random"))
    state.on_telemetry({"wall_s": 1.0, "time_s": 300.0, "total": 12, "delivered": 30, "tick_s": 0.0625, "robots": []})
    console = Console(file=io.StringIO(), width=120, record=True)
    console.print(render_progress(state))
    text = console.export_text()
    assert "delivered 30 (6.00 a minute; they come back)" in text and "t = 300 of 600 s" in text
    assert "30/12" not in text and "the first 12 deliveries, each tenth at: 10%:300" in text
    fresh = DashState(scenario=respawning("random"))
    fresh.on_telemetry({"wall_s": 1.0, "time_s": 5.0, "total": 12, "delivered": 0, "tick_s": 0.0625, "robots": []})
    console.print(render_progress(fresh))
    assert "no tenth of the first 12 deliveries yet" in console.export_text()
