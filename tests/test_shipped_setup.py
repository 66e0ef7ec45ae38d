"""CPFA-ARGoS's example as it ships, in our world: an arena without walls, CPFA-ARGoS's
placement rules, and layouts replayed from the ARGoS runs that placed them."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from experiments.report import report
from experiments.sweep import run_sweep
from experiments.sweep_file import load_sweep
from protocol.scenario import Scenario, ScenarioError, layout_points, layout_text
from protocol.seeds import LAYOUT, streams
from world import cpfa_argos_layouts as C
from world.core import place_resources, wall_side
from world.physics import Physics

SHIPPED = {"world.profile": "argos_shipped"}
HALF = 7 - 0.085


def obeys_cpfa_argos_rules(pts: np.ndarray, half: float = HALF, nest_r: float = 0.25) -> None:
    """What CPFA-ARGoS's generator guarantees of every item: a radius inside the forage
    range, two radii from every other, the nest radius plus one from the centre."""
    r = C.FOOD_RADIUS_M
    assert np.all(np.abs(pts) <= half - 2 * r + 1e-9)
    assert np.all(np.hypot(pts[:, 0], pts[:, 1]) >= nest_r + r - 1e-9)
    d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert d.min() >= 2 * r - 1e-9


@pytest.mark.parametrize("dist", ["random", "clustered", "powerlaw"])
def test_cpfa_argos_placement_keeps_its_generator_s_rules(dist):
    for seed in range(3):
        pts = C.place(dist, 48, HALF, 0.25, np.random.default_rng(seed))
        assert pts.shape == (48, 2)
        obeys_cpfa_argos_rules(pts)


def test_cpfa_argos_clusters_are_its_lattices():
    assert C.cluster_shape(48) == (4, 3) and C.cluster_shape(64) == (4, 4)
    pts = C.place("clustered", 48, HALF, 0.25, np.random.default_rng(4))
    for c in range(4):  # each cluster filled row by row from its lower-left item
        cl = pts[c * 12 : (c + 1) * 12] - pts[c * 12]
        assert np.allclose(cl[:4, 1], 0) and np.allclose(cl[:4, 0], [0, 0.15, 0.30, 0.45])
        assert np.allclose(cl[4:8, 1], 0.15) and np.allclose(cl[8:, 1], 0.30)
    power = C.place("powerlaw", 48, HALF, 0.25, np.random.default_rng(4))
    assert np.allclose(power[15] - power[0], [0.45, 0.45])  # one 4 x 4 first, then four 2 x 2
    assert np.allclose(power[19] - power[16], [0.15, 0.15])
    with pytest.raises(Exception, match="multiple of 4"):
        C.cluster_shape(50)


def test_the_shipped_profile_is_the_argos_profile_without_walls_on_the_example_s_grid():
    p = Scenario(preset="canonical").with_overrides(**SHIPPED).params
    argos = Scenario(preset="canonical").with_overrides(**{"world.profile": "argos"}).params
    assert not p.world.walls and p.world.placement == "cpfa_argos" and p.robot.start_spacing_m == 0.2
    assert p.robot == argos.robot.__class__(**{**vars(argos.robot), "start_spacing_m": 0.2})
    assert p.search == argos.search and p.cpfa == argos.cpfa


def test_without_walls_a_body_drives_out_of_the_arena_and_with_them_it_stops():
    def furthest(walls: bool) -> float:
        sc = Scenario(arena_m=14.0).with_overrides(**{"world.walls": walls})
        body = Physics(wall_side(sc), 0.085, np.array([[6.8, 0.0]]))
        z = body.read()
        for _ in range(40):
            z = body.step(np.array([0.16 + 0j]), 1 / 16)
        return float(z[0].real)

    assert furthest(True) < 7.0 - 0.085 + 0.05 < 7.0 + 0.1 < furthest(False)  # 40 ticks: 6.8 + 0.4 m


def test_a_scenario_replays_a_layout_it_is_given_and_refuses_a_wrong_one():
    sc = Scenario(resources=48, seed=9)
    pts = place_resources(sc, streams(sc)[LAYOUT])
    again = sc.with_overrides(**{"world.layout": layout_text(pts)})
    assert np.allclose(place_resources(again, np.random.default_rng(0)), pts, atol=1e-6)
    assert again.hash() != sc.hash()  # a replayed layout is part of the scenario
    with pytest.raises(ScenarioError, match="47 positions for 48"):
        sc.with_overrides(**{"world.layout": layout_text(pts[:47])})
    with pytest.raises(ScenarioError, match="not an 'x y' pair"):
        sc.with_overrides(**{"world.layout": "1 2; 3"})
    with pytest.raises(ScenarioError, match="outside"):
        Scenario(resources=1).with_overrides(**{"world.layout": "7.5 0"})
    assert layout_points("1.5 -2;0 3") == [(1.5, -2.0), (0.0, 3.0)]


SWEEP = """name = "replay"
seeds = 2
base_seed = 23
layouts = "placed.parquet"
[base]
algorithm = "cpfa"
preset = "canonical"
resources = 3
[base.params]
world.profile = "argos_shipped"
[axes]
distribution = ["random"]
"""


def test_a_sweep_replays_each_seed_s_recorded_layout_and_names_what_it_lacks(tmp_path):
    (tmp_path / "s.toml").write_text(SWEEP.replace('layouts = "placed.parquet"\n', ""))
    seeds = [t.scenario.seed for t in load_sweep(tmp_path / "s.toml").trials()]
    placed = ["1 1;2 2;3 3", "-1 -1;-2 -2;-3 -3"]
    rows = pd.DataFrame({"distribution": ["random"] * 2, "seed": seeds, "placed_layout": placed})
    rows.to_parquet(tmp_path / "placed.parquet")
    (tmp_path / "r.toml").write_text(SWEEP)
    replayed = load_sweep(tmp_path / "r.toml").trials()
    assert [t.scenario.params.world.layout for t in replayed] == placed
    rows.iloc[:1].to_parquet(tmp_path / "placed.parquet")
    with pytest.raises(ScenarioError, match=f"no random layout for seed {seeds[1]}"):
        load_sweep(tmp_path / "r.toml")
    pd.concat([rows, rows.assign(placed_layout="0 1;0 2;0 3")]).to_parquet(tmp_path / "placed.parquet")
    with pytest.raises(ScenarioError, match="two layouts"):
        load_sweep(tmp_path / "r.toml")


def test_the_layouts_cpfa_argos_placed_in_its_runs_keep_the_rules_we_read_from_its_generator():
    runs = pd.read_parquet(
        Path(__file__).resolve().parent.parent / "experiments/fidelity/results/shipped_argos.parquet"
    )
    assert len(runs) == 90 and runs["placed_layout"].notna().all()
    for dist, text in zip(runs["distribution"], runs["placed_layout"]):
        pts = np.array(layout_points(text))
        assert pts.shape == (48, 2)
        obeys_cpfa_argos_rules(pts)
        if dist == "clustered":  # four 4 x 3 lattices, row by row
            for c in range(4):
                cl = pts[c * 12 : (c + 1) * 12] - pts[c * 12]
                assert np.allclose(cl[:, 0], np.tile([0, 0.15, 0.30, 0.45], 3), atol=1e-6)
                assert np.allclose(cl[:, 1], np.repeat([0, 0.15, 0.30], 4), atol=1e-6)


@pytest.mark.slow
def test_a_replay_sweep_stopped_part_way_resumes_and_reports_as_one_comparison(tmp_path):
    """Each seed's replayed layout differs, as its seed does: neither a rerun nor the
    report takes it for another base."""
    (tmp_path / "s.toml").write_text(SWEEP.replace('layouts = "placed.parquet"\n', ""))
    seeds = [t.scenario.seed for t in load_sweep(tmp_path / "s.toml").trials()]
    placed = ["1 1;2 2;3 3", "-1 -1;-2 -2;-3 -3"]
    pd.DataFrame({"distribution": ["random"] * 2, "seed": seeds, "placed_layout": placed}).to_parquet(
        tmp_path / "placed.parquet"
    )
    text = SWEEP.replace('algorithm = "cpfa"\n', "").replace("[axes]\n", '[axes]\nalgorithm = ["cpfa", "gcfa"]\n')
    # keys, pairs and the report are tested, not foraging: short runs
    text = text.replace("resources = 3\n", "resources = 3\ntime_limit_s = 300.0\n")
    (tmp_path / "r.toml").write_text(text)
    (tmp_path / "first.toml").write_text(text.replace("seeds = 2", "seeds = 1"))  # its first seed
    out = tmp_path / "runs.parquet"
    assert len(run_sweep(load_sweep(tmp_path / "first.toml"), out, workers=1)) == 2
    again = run_sweep(load_sweep(tmp_path / "r.toml"), out, workers=1)
    assert len(again) == 4 and again["trial_key"].is_unique
    table, _, _ = report(out, tmp_path / "rep", make_plots=False)
    assert list(table["algorithm"]) == ["cpfa", "gcfa"] and list(table["n"]) == [2, 2]
