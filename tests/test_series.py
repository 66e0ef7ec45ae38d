"""A run as data: a trace's time series agree with the run's record."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from dashboard.series import messages, robot_series
from forage.cli import main

DATA = Path(__file__).parent / "data" / "dashboard"


@pytest.fixture(scope="module")
def default():
    return robot_series(str(DATA / "default.trace"), every_s=0.0), json.loads(
        (DATA / "default_record.json").read_text()
    )


def test_the_series_ends_as_the_record_does(default):
    series, record = default
    last = series[series["time_s"] == series["time_s"].max()]
    assert last["delivered"].iloc[0] == record["collected"] == 48
    assert last["time_s"].iloc[0] == pytest.approx(record["sim_time_s"], abs=0.5)
    assert sorted(series["robot"].unique()) == list(range(record["robots"]))


def test_the_tenths_from_the_series_are_the_record_s_within_a_frame(default):
    series, record = default
    per_frame = series.groupby("time_s")["delivered"].first()
    frame_gap = np.diff(per_frame.index).max()
    for k, t in enumerate(record["fraction_times_s"], 1):
        seen = per_frame[per_frame >= -(-k * 48 // 10)].index[0]  # the first frame that shows it
        assert t <= seen <= t + frame_gap


def test_each_robot_s_distance_from_the_series_is_within_a_tenth_of_the_record_s(default):
    series, record = default
    paths = sum(
        np.hypot(np.diff(g["x"]), np.diff(g["y"])).sum() for _, g in series.sort_values("time_s").groupby("robot")
    )
    # frames a sixth of a second to a few seconds apart cut corners: the sum is shorter, not longer
    assert 0.9 * record["distance_m"] <= paths <= record["distance_m"]


def test_forage_series_writes_parquet_pandas_reads_in_one_line(tmp_path, capsys):
    out = tmp_path / "s.parquet"
    assert main(["series", str(DATA / "run.trace"), "--out", str(out)]) == 0
    frame = pd.read_parquet(out)
    assert {"time_s", "robot", "x", "y", "state", "carrying", "delivered"} <= set(frame.columns)
    assert {kind for _, kind, _ in messages(str(DATA / "run.trace"))} == {"telemetry", "grid", "procs"}


def test_forage_sim_writes_the_trace_format_that_replay_plot_and_series_read(tmp_path, capsys):
    from dashboard.live import apply_message
    from dashboard.plot import picture, read
    from dashboard.replay import frames
    from dashboard.state import DashState

    trace = tmp_path / "sim.trace"
    argv = ["sim", "--robots", "4", "--arena", "6", "--resources", "6", "--seed", "2", "--json", "--trace", str(trace)]
    assert main(argv) == 0
    record = json.loads(capsys.readouterr().out)
    state = DashState()
    for _, kind, payload in frames(str(trace)):
        assert apply_message(state, kind, payload)  # every frame passes the codec's checks
    assert state.done and state.telemetry["delivered"] == record["collected"]
    assert [state.tenths.get(k) for k in range(1, 11)] == record["fraction_times_s"]
    series = robot_series(str(trace))
    assert series["delivered"].max() == record["collected"]
    assert picture(read(str(trace)), tmp_path / "sim.png").stat().st_size > 10_000
    # writing the trace changes nothing of the run
    from experiments.engine import run_trial
    from protocol.scenario import Scenario

    plain = run_trial(Scenario(robots=4, arena_m=6.0, resources=6, seed=2))
    assert plain["collection_times_s"] == record["collection_times_s"] and plain["distance_m"] == record["distance_m"]
