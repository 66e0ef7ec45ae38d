"""Where the robots' time goes (world.time_use): measured, never acted on, and adding up."""

import math

import pytest

from experiments.engine import run_trial
from protocol.scenario import Scenario
from world.time_use import TimeUse

SMALL = Scenario(robots=6, arena_m=7.0, resources=9, seed=3)
PHASES = ("nest", "departing", "to_block", "spiral", "searching", "surveying", "returning")


def measured(sc: Scenario) -> tuple[dict, dict]:
    with_use = run_trial(sc.with_overrides(**{"world.time_use": True}))
    return with_use, run_trial(sc)


def same_run(a: dict, b: dict) -> bool:
    keep = ("collection_times_s", "deliveries", "distance_m", "sim_steps", "final_visits")
    return all(a.get(k) == b.get(k) for k in keep)


@pytest.mark.parametrize("algorithm, profile", [("cpfa", "default"), ("gcfa", "default"), ("gcfa", "argos")])
def test_time_use_changes_nothing_and_adds_up(algorithm, profile):
    sc = SMALL.replace(algorithm=algorithm, preset="paper").with_overrides(**{"world.profile": profile})
    rec, plain = measured(sc)
    assert "time_use" not in plain and same_run(rec, plain)
    use = rec["time_use"]
    # one sample a simulated second for every robot, each in one phase
    spent = sum(v for k, v in use.items() if k.startswith("use.") and k.count(".") == 1 and k != "use.outside_s")
    assert spent == sc.robots * math.floor(rec["sim_time_s"])
    for phase in PHASES:
        assert use.get(f"use.edge.{phase}_s", 0) <= use.get(f"use.{phase}_s", 0)
    assert sum(v for k, v in use.items() if k.startswith("finds.")) == rec["collected"] == sc.resources
    assert {k for k in use if k.startswith("give_ups.")} <= {"give_ups.spiral", "give_ups.searching"}
    if algorithm == "gcfa":
        assert use["blocks_reached"] > 0 and use["use.spiral_s"] > 0 and use["finds.spiral"] > 0
        assert use.get("blocks_finished", 0) <= use["blocks_reached"]
    else:
        assert not {"blocks_reached", "use.to_block_s", "use.spiral_s", "finds.spiral"} & set(use)
    assert ("avoids" in use) == (profile == "argos")  # the argos body counts its manoeuvres


def test_the_edge_is_within_a_metre_and_outside_is_past_the_forage_range():
    import numpy as np

    use = TimeUse(half_m=7.0, forage_half_m=6.915, tick_s=1 / 16)
    phases = ["spiral", "searching", "to_block"]
    z = np.array([0.5 + 0.5j, 6.2 - 3j, -2 + 6.95j])
    use.sample(15, z, np.ones(3, dtype=bool), phases)  # not a whole second: no sample
    use.sample(16, z, np.ones(3, dtype=bool), phases)
    got = use.counters(None)
    assert got["use.spiral_s"] == got["use.searching_s"] == got["use.to_block_s"] == 1.0
    assert "use.edge.spiral_s" not in got and got["use.edge.searching_s"] == got["use.edge.to_block_s"] == 1.0
    assert got["use.outside_s"] == 1.0


def test_a_search_left_for_the_nest_is_a_give_up_and_a_find_is_not():
    use = TimeUse(half_m=7.0, forage_half_m=6.915, tick_s=1 / 16)
    for old, new in (("nest", "to_block"), ("to_block", "spiral"), ("spiral", "returning")):  # reached, given up
        use.phase(old, new)
    use.picked("spiral")  # a find: the survey, then home
    for old, new in (("spiral", "surveying"), ("surveying", "returning")):
        use.phase(old, new)
    got = use.counters(None)
    assert got == {"blocks_reached": 1, "give_ups.spiral": 1, "finds.spiral": 1}
