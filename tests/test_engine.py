import json
import subprocess
import sys

import numpy as np
import pytest

from experiments.engine import Trial, run_trial
from protocol.record import behaviour, tenth_thresholds
from protocol.scenario import Scenario

RECORD_FIELDS = {
    "algorithm",
    "preset",
    "seed",
    "robots",
    "arena_m",
    "resources",
    "distribution",
    "collected",
    "completion_time_s",
    "fraction_times_s",
    "distance_m",
    "sim_steps",
    "wall_s",
    "version",
    "git_commit",
    "git_dirty",
    "zenoh_version",
    "pymunk_version",
    "numpy_version",
    "numba_version",
}


def test_same_seed_same_record():
    sc = Scenario(robots=8, arena_m=8.0, resources=12, seed=3, time_limit_s=400.0)  # 8 of 12 in by then
    a, b = run_trial(sc), run_trial(sc)
    assert behaviour(a) == behaviour(b)
    assert behaviour(a) != behaviour(run_trial(sc.replace(seed=4)))


def test_layout_does_not_depend_on_the_algorithm():
    for dist in ("random", "clustered", "powerlaw"):
        a = Trial(Scenario(algorithm="cpfa", distribution=dist, seed=9)).world.resources
        b = Trial(Scenario(algorithm="gcfa", distribution=dist, seed=9)).world.resources
        assert np.array_equal(a, b)


def test_resources_are_conserved_at_every_tick():
    t = Trial(Scenario(robots=8, arena_m=8.0, resources=12, seed=5))
    while not t.finished:
        t.tick()
        assert t.world.resources_conserved()
    assert t.world.delivered == 12


def test_a_replicate_keeps_the_layout_and_draws_the_rest_afresh():
    from protocol.seeds import LAYOUT, streams

    sc = Scenario(seed=5, robots=4, arena_m=6.0, resources=8, time_limit_s=600.0)  # 3 and 5 in by then
    again = sc.with_overrides(**{"world.replicate": 1})
    own, other = streams(sc), streams(again)
    assert (own[LAYOUT].random(4) == other[LAYOUT].random(4)).all()
    assert all((a.random(4) != b.random(4)).all() for a, b in zip(own[1:], other[1:]))
    a, b = run_trial(sc), run_trial(again)
    assert a["collection_times_s"] != b["collection_times_s"]


def test_tenths_are_integer_ceilings():
    assert tenth_thresholds(48) == [5, 10, 15, 20, 24, 29, 34, 39, 44, 48]
    assert tenth_thresholds(12) == [2, 3, 4, 5, 6, 8, 9, 10, 11, 12]


def test_a_short_time_limit_censors_the_trial():
    r = run_trial(Scenario(seed=1, time_limit_s=60.0))
    assert r["censored"] and r["completion_time_s"] is None
    assert r["sim_steps"] == 960 and None in r["fraction_times_s"]


@pytest.mark.distributed  # starts a process
def test_forage_sim_json_prints_one_record(root):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "forage",
            "sim",
            "--json",
            "--robots",
            "4",
            "--arena",
            "6",
            "--resources",
            "6",
            "--seed",
            "2",
            "--algorithm",
            "cpfa",
            "--set",
            "search.arrival_m=0.1",
        ],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    record = json.loads(out.stdout)
    assert RECORD_FIELDS <= set(record)
    assert record["overrides"] == {"search.arrival_m": 0.1}
    assert len(record["fraction_times_s"]) == 10


@pytest.mark.distributed  # starts a process
def test_forage_sim_bad_value_is_a_clear_error(root):
    out = subprocess.run(
        [sys.executable, "-m", "forage", "sim", "--robots", "-2"],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "robots" in out.stderr and not out.stdout


@pytest.mark.distributed  # starts a process
def test_an_inprocess_trial_never_imports_zenoh(root):
    code = (
        "import sys; from experiments.engine import run_trial; from protocol.scenario "
        "import Scenario; run_trial(Scenario(robots=4, arena_m=6.0, resources=4)); "
        "print('zenoh' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "False", out.stderr


def test_spread_gates_wake_each_robot_first_at_its_own_start_tick():
    sc = Scenario(robots=12, arena_m=8.0, resources=6).with_overrides(**{"search.gate_phase": "spread"})
    trial = Trial(sc)
    first: dict[int, int] = {}
    for _ in range(12):
        for rid, obs in trial.observations.items():
            first.setdefault(rid, obs.tick)
        trial.tick()
    assert first == {i: i % sc.start_ticks for i in range(12)}  # not all at tick 0


@pytest.mark.distributed  # starts a process
@pytest.mark.parametrize("command", [["report", "/no/such/results.parquet"], ["replay", "/no/such/trace"]])
def test_a_missing_file_is_one_line_naming_it(root, command):
    out = subprocess.run(
        [sys.executable, "-m", "forage", *command], cwd=root, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0 and command[1] in out.stderr, out.stderr
