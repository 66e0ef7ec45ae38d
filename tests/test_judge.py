"""The judge's fast path for the common answer gives the verdict of its field-by-field
checks, on answers at, inside and beyond every bound."""

import itertools
import math

import numpy as np
import pytest

from protocol.judge import BrainFault, Judge, judge
from protocol.messages import Command, Observation, ServerRequest
from protocol.scenario import Scenario

SCENARIO = Scenario(robots=3, arena_m=6.0)
HALF = SCENARIO.arena_m / 2
OBS = Observation(1, 40, 0.0, 0.0, 0.0, False, False)
TARGETS = [None, (0.0, 0.0), (HALF, -HALF), (HALF + 1e-9, 0.0), (0.0, -HALF - 1e-9), (math.nan, 0.0), (math.inf, 0.0),
           (1, 0.0), [0.0, 0.0], (np.float64(1.0), 0.0), (0.0,), (True, 0.0), "x"]  # fmt: skip
WAKES = [41, 40, 39, 2**62, 2**62 + 1, 41.0, True, -1]
TOLERANCES = [0.0, -0.0, 100.0, 100.5, -1e-9, 0.05, 1, math.nan, None]
FLAGS = [True, False, 1, None]
STATES = ["", "search", "x" * 32, "x" * 33, "!failed", 7]
REQUESTS = [None, ServerRequest(1, 0, 3), ServerRequest(2, 0, 3), "nope"]


class Answers:
    def __init__(self, cmd):
        self.cmd = cmd

    def step(self, obs):
        return self.cmd


def verdict(fn):
    try:
        return ("taken", fn())
    except BrainFault as fault:
        return ("refused", fault.kind, fault.cause)


def commands():
    base = Command((0.0, 0.0), 41)
    for field, values in [
        ("target", TARGETS),
        ("wake_tick", WAKES),
        ("tolerance_m", TOLERANCES),
        ("sense", FLAGS),
        ("stop", FLAGS),
        ("state", STATES),
        ("request", REQUESTS),
    ]:
        for v in values:
            yield base._replace(**{field: v})
    for target, wake, state in itertools.product(TARGETS[:4], WAKES[:4], STATES[:4]):
        yield base._replace(target=target, wake_tick=wake, state=state)


@pytest.mark.parametrize("cmd", list(commands()), ids=repr)
def test_the_fast_path_and_the_field_checks_give_one_verdict(cmd):
    fast = verdict(lambda: Judge(SCENARIO, 0).ask(Answers(cmd), OBS))
    slow = verdict(lambda: judge(cmd, OBS, 0, HALF))
    assert fast == slow
    if fast[0] == "taken":
        assert fast[1] is cmd


def test_without_walls_a_target_may_lie_a_cell_past_the_edge_where_a_body_can_be():
    """A body kept in only by its targets overshoots the edge; its brain's next target from
    there (CPFA-ARGoS's walk and survey) lies past it, and is taken within a cell."""
    bare = SCENARIO.with_overrides(**{"world.walls": False})
    assert bare.reach_m == HALF + SCENARIO.cell_m and SCENARIO.reach_m == HALF
    for target, taken in [((HALF + 0.06, 0.0), True), ((0.0, -HALF - SCENARIO.cell_m), True),
                          ((HALF + SCENARIO.cell_m + 1e-9, 0.0), False)]:  # fmt: skip
        cmd = Command(target, 41)
        got = verdict(lambda cmd=cmd: Judge(bare, 0).ask(Answers(cmd), OBS))
        assert (got[0] == "taken") == taken, (target, got)
        assert verdict(lambda cmd=cmd: Judge(SCENARIO, 0).ask(Answers(cmd), OBS))[1] == "out-of-arena"
