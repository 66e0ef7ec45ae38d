"""forage check-server: the built-in strategies hold every row, and each row fails for
the strategy it is there to catch."""

import numpy as np
import pytest

from experiments.server_check import run_checks, scenario
from forage_api import Decision
from protocol.scenario import ScenarioError


class Forgetful:
    """Hands each robot its blocks in turn, but keeps the count in memory only."""

    def __init__(self, setup):
        self.rng, self.given = setup.rng, {}

    def decide(self, visit, board):
        if not visit.want_block:
            return Decision()
        k = self.given[visit.robot_id] = self.given.get(visit.robot_id, 0) + 1
        return Decision(block=(k % board.n, visit.robot_id % board.n))


class Remembers(Forgetful):
    def save(self):
        return {str(r): k for r, k in self.given.items()}

    def load(self, saved):
        self.given = {int(r): k for r, k in (saved or {}).items()}


class OffTheGrid(Forgetful):
    def decide(self, visit, board):
        return Decision(block=(board.n, 0)) if visit.want_block else Decision()


class LongWinded(Forgetful):
    def decide(self, visit, board):
        return Decision(fields={"why": "far too long a text for a reply's field"})


class Unseeded(Forgetful):
    def decide(self, visit, board):
        x = float(np.random.default_rng().uniform(-1, 1))  # not the server's stream
        return Decision(waypoint=(x, 0.0))


class Hoards(Forgetful):
    def decide(self, visit, board):
        self.given[len(self.given)] = bytes(4096)
        return Decision()


def _held(name: str, skip=("lockstep",)) -> dict[str, bool]:
    return {r.check: r.held for r in run_checks(scenario(name), skip)}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["cpfa", "gcfa", "gcfa_plus"])
def test_the_built_in_strategies_hold_every_check(name):
    assert all(_held(name).values())


@pytest.mark.slow
def test_a_strategy_that_forgets_its_state_at_a_restart_fails_that_check_only():
    skip = ("lockstep", "state", "replies")
    assert _held("test_server_check:Forgetful", skip) == {
        "meets the API": True,
        "same seed, same record": True,
        "restart from the store": False,
    }
    assert all(_held("test_server_check:Remembers", skip).values())


@pytest.mark.slow
def test_a_block_off_the_grid_long_fields_an_unseeded_draw_and_a_hoard_each_fail_their_check():
    assert not _held("test_server_check:OffTheGrid", ("lockstep", "state", "restart"))["every reply valid"]
    assert not _held("test_server_check:LongWinded", ("lockstep", "state", "restart"))["every reply valid"]
    assert not _held("test_server_check:Unseeded", ("lockstep", "state", "restart", "replies"))[
        "same seed, same record"
    ]
    assert not _held("test_server_check:Hoards", ("lockstep", "restart", "replies", "repeatable"))["bounded state"]


def test_an_unknown_check_and_an_unknown_strategy_are_one_line():
    with pytest.raises(ScenarioError, match="--skip speed: no such check"):
        run_checks(scenario("gcfa"), ("speed",))
    rows = run_checks(scenario("nope"))
    assert len(rows) == 1 and not rows[0].held and "no such server strategy" in rows[0].seen
