"""forage plot: the committed traces as a picture and a film, read back as images."""

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from dashboard import plot
from forage.cli import main

DATA = Path(__file__).parent / "data" / "dashboard"


@pytest.fixture(scope="module")
def small():
    return plot.read(str(DATA / "run.trace")), json.loads((DATA / "record.json").read_text())


def test_a_trace_reads_as_its_record_says(small):
    run, record = small
    assert run.delivered[-1] == record["collected"] and run.total == record["resources"]
    assert run.times[-1] == pytest.approx(record["sim_time_s"], abs=1.0)
    assert np.count_nonzero(~np.isnan(run.gone_at)) == record["collected"]  # each collected resource, once
    assert run.grid is not None and run.half == pytest.approx(record["arena_m"] / 2)


def test_the_picture_holds_tracks_resources_nest_and_legend(small, tmp_path):
    run, _ = small
    png = plot.picture(run, tmp_path / "run.png")
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape == (960, 1200, 3)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200  # not blank: tracks, shades, colour bars
    nest = np.all(np.abs(img.astype(int) - (255, 51, 51)) <= 12, axis=2)  # red at 0.8 over white
    assert nest.sum() > 50  # the nest, and its patch in the legend
    dark_purple = np.all(np.abs(img.astype(int) - (68, 1, 84)) <= 20, axis=2)  # viridis' first colour
    assert dark_purple.sum() > 20  # the collection-time colour bar


def test_the_film_has_its_frames_each_with_its_time(small, tmp_path):
    run, _ = small
    gif = plot.film(run, tmp_path / "run.gif", frames=12)
    with Image.open(gif) as im:
        assert im.n_frames == 12
        shots = []
        for k in (0, im.n_frames - 1):
            im.seek(k)
            shots.append(np.asarray(im.convert("L")))
    assert all(len(np.unique(s)) > 8 for s in shots)  # not blank
    assert (shots[0] != shots[1]).sum() > 100  # robots moved, the clock changed


def test_a_long_trace_is_sampled_to_a_bound_over_its_whole_length(monkeypatch):
    monkeypatch.setattr(plot, "MAX_SAMPLES", 50)
    run = plot.read(str(DATA / "default.trace"))
    assert len(run.times) <= 50 and run.times[0] < 30 and run.times[-1] == pytest.approx(3110.5, abs=1)
    gaps = np.diff(run.times)
    assert gaps.max() < 4 * np.median(gaps)  # evenly spread, not the end crowded


def test_forage_plot_writes_both_and_refuses_what_is_no_trace(tmp_path, capsys):
    assert (
        main(
            [
                "plot",
                str(DATA / "run.trace"),
                "--out",
                str(tmp_path / "a.png"),
                "--film",
                str(tmp_path / "a.gif"),
                "--frames",
                "5",
            ]
        )
        == 0
    )
    assert (tmp_path / "a.png").stat().st_size > 10_000 and Image.open(tmp_path / "a.gif").n_frames == 5
    capsys.readouterr()
    assert main(["plot", str(Path(__file__).parent.parent / "README.md"), "--out", str(tmp_path / "b.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a trace of forage up --trace" in err


def test_plot_and_series_of_a_trace_cut_short_write_what_it_holds_and_say_so(tmp_path, capsys):
    cut = tmp_path / "cut.trace"
    data = (DATA / "run.trace").read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    assert main(["plot", str(cut), "--out", str(tmp_path / "cut.png")]) == 1
    out = capsys.readouterr().out
    assert (tmp_path / "cut.png").exists() and f"forage plot: {cut}: cut off after t = " in out
    assert main(["series", str(cut), "--out", str(tmp_path / "cut.parquet")]) == 1
    out = capsys.readouterr().out
    assert (tmp_path / "cut.parquet").exists() and f"forage series: {cut}: cut off after t = " in out


def test_a_trace_s_scenario_names_the_picture_and_a_bad_one_is_left_unread(tmp_path):
    import msgpack

    from dashboard.replay import SCENARIO, scenario_frame
    from protocol.scenario import Scenario

    body = (DATA / "run.trace").read_bytes()
    named = tmp_path / "named.trace"
    named.write_bytes(scenario_frame(Scenario(algorithm="cpfa", robots=6, arena_m=7.0, seed=9)) + body)
    run = plot.read(str(named))
    assert run.name == "cpfa, 6 robots, 48 resources (random), seed 9" and run.nest_radius_m > 0
    assert plot.title(run).startswith(run.name + "\n")
    for bad in (b"[" * 30_000, b'{"robots": -3}', b'{"no_such_field": 1}', b"\xff" * 10):
        odd = tmp_path / "odd.trace"
        odd.write_bytes(msgpack.packb([0.0, SCENARIO, bad]) + body)
        run = plot.read(str(odd))
        assert run.scenario is None and run.nest_radius_m == plot.NEST_RADIUS_M and run.frames > 0


@pytest.mark.distributed
def test_a_lockstep_trace_draws_what_forage_sim_s_trace_of_the_same_seed_draws(tmp_path, capsys):
    args = ["--robots", "4", "--arena", "6", "--resources", "8", "--seed", "3"]
    assert main(["sim", *args, "--json", "--trace", str(tmp_path / "sim.trace")]) == 0
    expected = json.loads(capsys.readouterr().out)
    assert main(["up", *args, "--json", "--trace", str(tmp_path / "up.trace")]) == 0
    record = json.loads(capsys.readouterr().out)
    sim, up = plot.read(str(tmp_path / "sim.trace")), plot.read(str(tmp_path / "up.trace"))
    assert up.name == sim.name == "gcfa, 4 robots, 8 resources (random), seed 3"
    assert up.grid["visits"] == sim.grid["visits"] and up.grid["reservations"] == sim.grid["reservations"]
    assert sum(up.grid["visits"]) == record["store"]["visits"] and record["collected"] == expected["collected"]
    assert up.times[-1] == sim.times[-1] == record["sim_time_s"]
    assert abs(up.frames - sim.frames) <= 2, (up.frames, sim.frames)  # a frame each simulated second
    assert up.frames >= record["sim_time_s"] - 2


def test_the_film_shows_the_grid_as_of_each_frame_and_ids_for_its_robots(small, tmp_path):
    run, _ = small
    assert len(run.grids) >= 2 and run.grids[0][1].sum() < run.grids[-1][1].sum()  # the grid grows
    assert len(run.grids) <= plot.MAX_GRIDS
    gif = plot.film(run, tmp_path / "run.gif", frames=4)
    with Image.open(gif) as im:
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB")).astype(int)
    grey = (np.abs(last[..., 0] - last[..., 1]) < 4) & (np.abs(last[..., 1] - last[..., 2]) < 4)
    shades = {tuple(v) for v in last[grey][:, :1].tolist()}
    assert len(shades) > 5  # the heat map's greys, not a white arena
