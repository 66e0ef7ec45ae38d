"""API 1.1: the complete controller of docs/controllers.md runs as printed, in process,
in a lockstep deployment (equal records) and through check-controller; it reads only its
World view, and leaves the requests' identity and trips to the harness's base class."""

import re
from pathlib import Path

import pytest

from experiments.controller_check import run_checks, small
from experiments.engine import run_trial
from forage.cli import main
from forage_api import Controller, World
from protocol.record import behaviour
from protocol.scenario import Scenario

DOC = Path(__file__).resolve().parent.parent / "docs" / "controllers.md"
EXAMPLE = re.search(r"<!-- example: begin -->\n```python\n(.*?)```\n<!-- example: end -->", DOC.read_text(), re.S)


@pytest.fixture
def mywalk(tmp_path, monkeypatch):
    (tmp_path / "mywalk.py").write_text(EXAMPLE.group(1))
    monkeypatch.chdir(tmp_path)
    return "mywalk:RandomWalk"


def _small(name: str) -> Scenario:
    return Scenario(algorithm=name, robots=4, arena_m=6.0, resources=10, seed=2, time_limit_s=1500.0)


def test_the_documented_controller_runs_as_printed(mywalk, capsys):
    assert main(["sim", "--algorithm", mywalk, "--robots", "4", "--arena", "6", "--resources", "10"]) == 0
    record = run_trial(_small(mywalk))
    assert record["collected"] > 0 and "brain_faults" not in record
    c = record["counters"]
    assert c["requests"] > 0 and c["laid"] > 0 and c.get("rejected", 0) == 0  # every request its own, one a visit
    assert record["controller_api"] == "1.1" and record["controller_source"]


def test_a_request_left_without_identity_is_filled_in_by_the_harness(mywalk):
    from forage_api import NEVER, Command, ServerRequest
    from protocol.judge import Judge
    from protocol.messages import Observation

    sc = _small(mywalk)
    judge = Judge(sc, boot_id=1)

    class Asks:
        def step(self, obs):
            return Command(None, NEVER, request=ServerRequest(want_waypoint=True))

    obs = Observation(3, 10, 0.0, 0.0, 0.0, True, False)
    first, second = judge.ask(Asks(), obs), judge.ask(Asks(), obs._replace(tick=11))
    assert first.request[:3] == (3, 1, 1) and second.request[:3] == (3, 1, 2)


def test_the_world_view_says_what_a_brain_may_know():
    sc = Scenario(arena_m=10.0, robots=8, resources=10)
    world = Controller(__import__("forage_api").Setup(0, 0, sc, None, ())).world
    assert isinstance(world, World) and world.version == "1.1"
    assert (world.arena_m, world.robots, world.grid_n, world.gate_ticks) == (10.0, 8, 10, 8)
    assert world.forage_m == 5.0 - sc.params.world.forage_margin_m


@pytest.mark.distributed
def test_the_documented_controller_gives_the_inprocess_record_in_lockstep(mywalk):
    from deploy.launcher import Launcher
    from deploy.run import run_deployment

    sc = _small(mywalk).replace(time_limit_s=500.0)
    expected = behaviour(run_trial(sc))
    record = run_deployment(Launcher(sc), callback_errors="raise")
    assert {k: record[k] for k in expected} == expected


@pytest.mark.slow
def test_the_documented_controller_passes_check_controller_in_process(mywalk):
    rows = run_checks(small(mywalk), skip=("lockstep", "paced"))
    assert [r.check for r in rows if not r.held] == [], rows
