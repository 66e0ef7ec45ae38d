"""Obstacles in the arena: refused at the door when they cannot be, met by every body,
seen by both proximity sensors, kept clear by the placement and by the server's blocks,
and drawn wherever the arena is."""

import io
import json
import math
import re
from pathlib import Path

import numpy as np
import psutil
import pytest
from PIL import Image
from rich.console import Console

from central_server.grid import VisitationGrid, select_block
from dashboard import plot
from dashboard.render import render_map
from dashboard.state import DashState
from deploy.launcher import Launcher
from experiments.engine import Trial, run_trial
from forage.cli import main
from protocol.obstacles import THICKNESS_M, Obstacles, covered_cells, obstacles_of
from protocol.scenario import Scenario, ScenarioError, load_scenario, scenario_from_mapping
from world import distributions
from world.sensing import ProximitySensor, RingProximitySensor

ROOT = Path(__file__).parent.parent
TWO_ROOMS = ROOT / "examples" / "worlds" / "two_rooms.toml"
MIXED = [{"box": [-7.0, 1.9, -1.2, 2.1]}, {"circle": [3.0, -3.0, 0.6]}, {"polygon": [[-5, -2], [-3, -2], [-4, -4]]}]

BAD = [
    ([{"box": [-1, -1, 1, 1]}], "obstacles[0]: blocks the nest"),
    ([{"circle": [0.5, 0.0, 0.2]}], "obstacles[0]: blocks the nest"),
    ([{"box": [6, 3, 7.5, 4]}], "obstacles[0]: reaches past the arena's edge (±7 m)"),
    (
        [{"box": [3, 3, 4, 4]}, {"polygon": [[2, 2], [4, 4], [4, 2], [2, 4]]}],
        "obstacles[1]: the polygon crosses itself",
    ),
    ([{"polygon": [[2, 2], [3, 3], [4, 4]]}], "obstacles[0]: the polygon encloses no area"),
    ([{"box": [3, 3, 2, 4]}], "obstacles[0]: a box is [x0, y0, x1, y1] with x0 < x1 and y0 < y1"),
    ([{"circle": [3, 3, -1]}], "obstacles[0]: a circle's radius must be positive"),
    ([{"box": [3, 3, "x", 4]}], "obstacles[0]: expected finite numbers"),
    ([{"wall": [3, 3, 4, 4]}], "obstacles[0]: expected one of box"),
]


@pytest.mark.parametrize("obstacles, says", BAD, ids=[s for _, s in BAD])
def test_a_world_that_cannot_be_is_one_line_from_the_command_line(tmp_path, capsys, obstacles, says):
    lines = [f"[[obstacles]]\n{next(iter(o))} = {list(o.values())[0]!r}\n".replace("'", '"') for o in obstacles]
    path = tmp_path / "world.toml"
    path.write_text("".join(lines))
    assert main(["sim", "--scenario", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err


def test_resources_that_cannot_be_placed_are_one_line_before_anything_runs(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(distributions, "MAX_TRIES", 2000)  # the same refusal, sooner
    path = tmp_path / "full.toml"
    rooms = "[[obstacles]]\nbox = [-3, -3, 3, -1.0]\n[[obstacles]]\nbox = [-3, 1.0, 3, 3]\n"
    path.write_text(f"arena_m = 6.0\nresources = 400\n{rooms}")
    assert main(["sim", "--scenario", str(path)]) == 2
    assert capsys.readouterr().err.strip() == "forage: resources: could not place 400 random resources in the arena"
    before = psutil.Process().children(recursive=True)
    with pytest.raises(ScenarioError, match="could not place a"):
        Launcher(load_scenario(path).replace(distribution="clustered"))
    assert psutil.Process().children(recursive=True) == before


def test_a_layout_point_inside_an_obstacle_and_argos_placement_are_refused():
    box = [{"box": [2, 2, 3, 3]}]
    with pytest.raises(ScenarioError, match="world.layout: position 1 lies inside an obstacle"):
        Scenario(resources=2, obstacles=box).with_overrides(**{"world.layout": "4 4;2.5 2.5"})
    with pytest.raises(ScenarioError, match="cpfa_argos places resources without regard to obstacles"):
        Scenario(obstacles=box).with_overrides(**{"world.placement": "cpfa_argos"})


def test_an_open_arena_is_the_scenario_it_was_and_obstacles_travel_as_tables():
    assert "obstacles" not in Scenario().to_dict()
    sc = load_scenario(TWO_ROOMS)
    assert [o.to_dict() for o in sc.obstacles] == [{"box": [-7.0, 1.9, -1.2, 2.1]}, {"box": [0.0, 1.9, 7.0, 2.1]}]
    again = scenario_from_mapping(json.loads(json.dumps(sc.to_dict())))  # as it travels to each process
    assert again == sc and again.hash() == sc.hash() != sc.replace(obstacles=()).hash()


def test_inside_and_nearest_agree_with_a_fine_sampling_of_each_outline():
    shapes = Obstacles(obstacles_of(MIXED))
    rng = np.random.default_rng(1)
    z = rng.uniform(-7, 7, 1500) + 1j * rng.uniform(-7, 7, 1500)
    outline = []
    for o in shapes.items:
        if o.kind == "circle":
            c, r = complex(*o.points[0]), o.radius
            outline.append(c + r * np.exp(1j * np.linspace(0, 2 * math.pi, 2000)))
        else:
            pts = [complex(*p) for p in o.points]
            outline += [a + (b - a) * np.linspace(0, 1, 1000) for a, b in zip(pts, pts[1:] + pts[:1])]
    edge = np.concatenate(outline)
    sampled = np.abs(z[:, None] - edge[None, :]).min(axis=1)
    gap, at = shapes.nearest(z)
    inside = shapes.inside(z)
    assert np.allclose(gap[~inside], sampled[~inside], atol=2e-3) and (~inside).sum() > 1000
    assert np.allclose(np.abs(z - at)[~inside], gap[~inside])
    box = (z.real > -7) & (z.real < -1.2) & (z.imag > 1.9) & (z.imag < 2.1)
    disc = np.abs(z - (3 - 3j)) < 0.6
    tri = (z.imag < -2) & (z.imag > -4 + 2 * np.abs(z.real + 4))
    assert (inside == (box | disc | tri)).all() and inside.sum() > 5


def test_placement_keeps_every_resource_clear_of_the_obstacles_in_each_distribution():
    for distribution in ("random", "clustered", "powerlaw"):
        sc = Scenario(distribution=distribution, resources=96, seed=3, obstacles=MIXED)
        world = Trial(sc).world
        clear = Obstacles(sc.obstacles).clear(world.resources, distributions.MIN_SPACING_M)
        assert clear.all(), distribution


def test_bodies_meet_the_obstacles_and_never_pass_into_them():
    sc = Scenario(algorithm="cpfa", seed=2, obstacles=MIXED, time_limit_s=400.0)
    trial, shapes, closest = Trial(sc), Obstacles(obstacles_of(MIXED)), np.inf
    while not trial.finished:
        trial.tick()
        assert not shapes.inside(trial.world.z).any()
        closest = min(closest, float(shapes.gap(trial.world.z).min()))
    # robots came up against them, and stayed outside within pymunk's contact slop, as at
    # the arena's own walls (about 3 cm of a pushing body's 8.5 cm radius)
    assert 0.0 < closest < sc.params.robot.radius_m + THICKNESS_M


@pytest.mark.parametrize("ring", [False, True], ids=["nearest", "ring"])
def test_both_sensors_see_an_obstacle_ahead_and_aside(ring):
    shapes = Obstacles(obstacles_of([{"box": [1.0, -1.0, 2.0, 1.0]}, {"circle": [-2.0, 0.0, 0.5]}]))
    args = (0.085, 0.1, 7.0, 0.01)
    sensor = RingProximitySensor(*args, 6.99, shapes) if ring else ProximitySensor(*args, shapes)
    face = 1.0 - THICKNESS_M if ring else 1.0  # the ring sees the wall's face; the nearest, its line
    z = np.array([face - 0.085 - 0.05 + 0j, -2.5 - 0.085 - 0.05 + 0j, 5 + 5j])  # 5 cm off each
    got = sensor.sense(1, z, np.zeros(3))  # both facing the obstacle
    assert set(got) == {0, 1} and abs(got[0]) < 1e-6 and abs(got[1]) < 1e-6
    got = sensor.sense(1, z, np.array([math.pi / 2, math.pi, 0.0]))  # the box to the right; the disc behind
    assert math.isclose(got[0], -math.pi / 2, abs_tol=1e-6) and math.isclose(abs(got[1]), math.pi, abs_tol=1e-6)


def test_the_server_never_centres_a_block_on_a_covered_cell():
    sc = Scenario(obstacles=[{"box": [-7.0, -7.0, -2.0, -2.0]}])
    covered = covered_cells(sc.shapes, sc.arena_m, sc.cell_m)
    assert covered.sum() == 25 and covered[:5, :5].all()
    grid = VisitationGrid(sc.arena_m, sc.cell_m)
    grid.visits[5:, :] = 5
    grid.visits[:, 5:] = 5  # the least-visited blocks lie under the box, or along its edge
    rng = np.random.default_rng(0)
    centres = {select_block(grid, 3, rng, covered=covered) for _ in range(200)}
    assert centres and not any(covered[c] for c in centres)
    under = {(x, y) for x in (1, 2, 3) for y in (1, 2, 3)}  # without the mask: under the box
    assert {select_block(grid, 3, np.random.default_rng(k)) for k in range(40)} <= under


@pytest.mark.slow
def test_the_two_room_example_runs_and_its_robots_pass_the_door():
    sc = load_scenario(TWO_ROOMS).replace(time_limit_s=1500.0)
    record = run_trial(sc)
    beyond = [d for d in record["deliveries"] if d[4] > 2.1]  # taken in the room beyond the door
    assert len(beyond) > 10 and record["respawned"] > 0
    assert record["obstacles"] == [o.to_dict() for o in sc.obstacles]


def test_the_picture_the_film_and_the_dashboard_draw_the_obstacles(tmp_path):
    run = plot.read(str(ROOT / "tests" / "data" / "dashboard" / "run.trace"))
    half = run.half
    run.scenario = Scenario(arena_m=2 * half, obstacles=[{"box": [-half, half / 2, -0.3 * half, half / 2 + 0.4]}])
    grey = (105, 105, 105)  # matplotlib's dimgrey
    img = np.asarray(Image.open(plot.picture(run, tmp_path / "run.png")).convert("RGB")).astype(int)
    assert np.all(np.abs(img - grey) <= 3, axis=2).sum() > 500
    with Image.open(plot.film(run, tmp_path / "run.gif", frames=3)) as im:
        frame = np.asarray(im.convert("RGB")).astype(int)
    assert np.all(np.abs(frame - grey) <= 6, axis=2).sum() > 100
    state = DashState(scenario=run.scenario)
    state.on_telemetry({"wall_s": 0.0, "time_s": 0.0, "total": 1, "delivered": 0, "tick_s": 0.0625, "robots": []})
    console = Console(file=io.StringIO(), width=60, record=True)
    console.print(render_map(state, 60, 30))
    text = console.export_text()
    assert text.count("█") > 10 and "█=obstacle" in text


CORRIDOR = ROOT / "examples" / "worlds" / "corridor.toml"


@pytest.mark.parametrize(
    "boundary, says",
    [
        ({"box": [-3.0, -3.0, 20.0, 3.0]}, "boundary: reaches past the arena's square (±17 m)"),
        ({"box": [-0.5, -3.0, 16.0, 3.0]}, "boundary: the nest must lie inside it, at least 0.89 m from its edges"),
        ({"box": [2.0, -3.0, 16.0, 3.0]}, "boundary: the nest must lie inside it"),
        ({"circle": [0.0, 0.0, 5.0]}, "boundary: a box or a polygon"),
    ],
)
def test_a_boundary_that_cannot_be_is_refused_in_one_line(boundary, says):
    with pytest.raises(ScenarioError, match=re.escape(says)):
        load_scenario(CORRIDOR).replace(boundary=boundary)


def test_a_boundary_shapes_the_arena_for_bodies_resources_and_the_server():
    sc = load_scenario(CORRIDOR).replace(time_limit_s=300.0)
    assert scenario_from_mapping(json.loads(json.dumps(sc.to_dict()))) == sc
    assert "boundary" not in Scenario().to_dict() and sc.hash() != sc.replace(boundary=None).hash()
    covered = covered_cells(sc.shapes, sc.arena_m, sc.cell_m)
    assert covered.sum() == 34 * 34 - 20 * 6  # every cell outside the 20 x 6 m rectangle
    trial = Trial(sc)
    inside = ~sc.shapes.inside(trial.world.resources)
    assert inside.all() and (trial.world.resources.real > -3).all()
    while not trial.finished:
        trial.tick()
        assert not sc.shapes.inside(trial.world.z).any()  # no body ever leaves the rectangle
    board = trial.server.grid
    assert board.reservations.sum() > 0 and not (board.covered & (board.reservations > 0)).any()
