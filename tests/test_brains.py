"""Every CPFA transition, and GCFA's queue, batch and grid-guided search, from synthetic wakes."""

import math

import numpy as np
import pytest

from protocol.messages import Observation, ServerReply
from protocol.scenario import Scenario
from robot_agent.registry import make_brain

HALF = 4 - 0.085


def brain(alg="cpfa", **overrides):
    sc = Scenario(algorithm=alg, robots=4, arena_m=8.0).with_overrides(**overrides)
    return make_brain(sc, 0, np.random.default_rng(0), boot_id=3)


def obs(tick, x=0.0, y=0.0, in_nest=None, **kw):
    if in_nest is None:
        in_nest = math.hypot(x, y) <= 0.25
    return Observation(
        robot_id=0,
        tick=tick,
        x=x,
        y=y,
        heading=kw.pop("heading", 0.0),
        in_nest=in_nest,
        carrying=kw.pop("carrying", False),
        **kw,
    )


def reply(trip, **kw):
    return ServerReply(robot_id=0, trip=trip, acked=True, **kw)


def leave_nest(b, tick=0, **kw):
    c = b.step(obs(tick))
    assert c.request is not None and c.wake_tick == tick + 1
    return c, b.step(obs(tick + 1, reply=reply(c.request.trip, **kw)))


def test_time_zero_is_a_nest_decision_asking_the_server():
    c = brain().step(obs(0, 0.45, 0.45))
    assert c.state == "nest" and c.target is None
    assert c.request.want_waypoint and not c.request.want_block
    g = brain("gcfa").step(obs(0, 0.45, 0.45))
    assert g.request.want_block and g.request.boot_id == 3


def test_no_waypoint_means_an_uninformed_departure_to_a_wall():
    b = brain()
    _, c = leave_nest(b)
    assert c.state == "departing"
    assert max(abs(c.target[0]), abs(c.target[1])) == pytest.approx(HALF)
    assert c.wake_tick == 80 and not c.sense  # the 5 s Ps gate; no sensing while travelling


def test_ps_switches_to_searching_only_at_its_gate():
    b = brain(**{"cpfa.p_switch_search": 1.0})
    leave_nest(b)
    c = b.step(obs(40, 1.0, 0.0, arrived=True))  # reached the wall point between gates
    assert c.state == "departing"
    c = b.step(obs(80, 1.0, 0.0))
    assert c.state == "searching" and c.sense
    assert math.dist(c.target, (1.0, 0.0)) == pytest.approx(0.08)
    b0 = brain(**{"cpfa.p_switch_search": 0.0})
    leave_nest(b0)
    assert b0.step(obs(80, 1.0, 0.0)).state == "departing"


def searching(alg="cpfa", **overrides):
    b = brain(alg, **{"cpfa.p_switch_search": 1.0, **overrides})
    leave_nest(b)
    assert b.step(obs(80, 1.0, 1.0)).state == "searching"
    return b


def test_searching_steps_every_half_second_and_gives_up_only_at_the_five_second_gate():
    b = searching(**{"cpfa.p_give_up": 1.0})
    c = b.step(obs(88, 1.0, 1.0))
    assert c.state == "searching" and c.wake_tick == 96 and c.tolerance_m == 0.0
    c = b.step(obs(160, 1.0, 1.0))
    assert c.state == "returning" and c.target == (0.0, 0.0)


def test_a_find_is_surveyed_for_a_full_turn_then_brought_home():
    b = searching()
    c = b.step(obs(88, 2.0, 1.0, picked_up=True, density=3, carrying=True))
    turn_ticks = round(2 * math.pi / 1.14 * 16)
    assert c.state == "surveying" and c.target is None and c.wake_tick == 88 + turn_ticks
    c = b.step(obs(88 + turn_ticks, 2.0, 1.0, carrying=True))
    assert c.state == "returning"


def test_in_the_nest_site_fidelity_and_pheromone_follow_the_find():
    # PoissonCDF(k; lambda) is the probability: a rate of 0 makes both certain
    b = searching(**{"cpfa.site_fidelity_rate": 0.0, "cpfa.lay_pheromone_rate": 0.0})
    b.step(obs(88, 2.0, 1.0, picked_up=True, density=3, carrying=True))
    b.step(obs(200, 2.0, 1.0, carrying=True))
    c = b.step(obs(400, 0.1, 0.0, delivered=True))
    assert c.state == "nest"
    assert c.request.lay_at == (2.0, 1.0) and not c.request.want_waypoint
    c = b.step(obs(401, reply=reply(c.request.trip)))
    assert c.state == "departing" and c.target == (2.0, 1.0) and c.wake_tick > 2**60
    c = b.step(obs(600, 2.0, 1.0, arrived=True))
    assert c.state == "searching" and b.informed


def test_without_fidelity_the_server_waypoint_is_followed():
    b = brain(**{"cpfa.site_fidelity_rate": 100.0})
    _, c = leave_nest(b, waypoint=(-1.0, 2.0))
    assert c.target == (-1.0, 2.0) and b.informed


def test_after_a_give_up_the_reference_rule_still_asks_for_a_waypoint_and_follows_it():
    b = searching(**{"cpfa.p_give_up": 1.0})
    b.step(obs(160, 1.0, 1.0))
    c = b.step(obs(300, 0.0, 0.1, in_nest=True))
    assert c.request.lay_at is None and c.request.want_waypoint  # never lays: nothing was found
    c = b.step(obs(301, 0.0, 0.1, in_nest=True, reply=reply(c.request.trip, waypoint=(-1.0, 2.0))))
    assert c.target == (-1.0, 2.0) and b.informed


def test_after_a_give_up_the_first_read_rule_asks_for_nothing():
    b = searching(**{"cpfa.p_give_up": 1.0, "cpfa.waypoint_after_give_up": False})
    b.step(obs(160, 1.0, 1.0))
    c = b.step(obs(300, 0.0, 0.1, in_nest=True))
    assert c.request.lay_at is None and not c.request.want_waypoint


def test_a_lost_server_falls_back_to_the_uninformed_search():
    b = brain("gcfa")
    c = b.step(obs(0))
    c = b.step(obs(1, server_lost=True))
    assert c.state == "departing" and not b.informed and not b.blocks.to_block


def test_informed_walk_counts_its_steps():
    b = brain()
    leave_nest(b, waypoint=(1.0, 1.0))
    b.step(obs(100, 1.0, 1.0, arrived=True))
    assert b.informed_steps == 1
    b.step(obs(106, 1.0, 1.0))  # not a gate: no step
    b.step(obs(112, 1.0, 1.0))
    assert b.informed_steps == 2


# -- GCFA -----------------------------------------------------------------------------------


def test_gcfa_departs_to_the_block_and_spirals_through_its_nine_cells():
    b = brain("gcfa", **{"gcfa.spiral_give_up": False})
    _, c = leave_nest(b, block=(4, 4))
    cx, cy = c.target
    assert 0.0 <= cx <= 1.0 and 0.0 <= cy <= 1.0  # a point in the centre cell (4, 4)
    assert c.tolerance_m == 0.224 and c.state == "to_block"
    tick, points = 100, [c.target]
    c = b.step(obs(tick, cx, cy, arrived=True))
    while c.state == "spiral":
        points.append(c.target)
        tick += 3
        c = b.step(obs(tick, *c.target, arrived=True))
    assert c.state == "searching"  # after the 81st point: the random walk
    assert len(points) == 81
    cells = [(math.floor(x + 4), math.floor(y + 4)) for x, y in points[::9]]
    assert cells == [(4, 4), (5, 4), (5, 5), (4, 5), (3, 5), (3, 4), (3, 3), (4, 3), (5, 3)]


def test_spiral_give_up_switch():
    for give_up, state in ((True, "returning"), (False, "spiral")):
        b = brain("gcfa", **{"cpfa.p_give_up": 1.0, "gcfa.spiral_give_up": give_up})
        _, c = leave_nest(b, block=(4, 4))
        b.step(obs(100, *c.target, arrived=True))
        assert b.step(obs(160, *c.target)).state == state


def test_visit_queue_logs_every_25_s_searching_and_is_bounded():
    b = searching("gcfa", **{"gcfa.queue_max": 20, "cpfa.p_give_up": 0.0})
    for k in range(1, 2000):
        b.step(obs(80 + 8 * k, 1.0, 1.0))
    assert len(b.log) == 20  # 1000 s searching -> 40 logs, the oldest dropped


def test_frozen_batch_is_resent_unchanged_until_acknowledged():
    b = searching("gcfa", **{"cpfa.p_give_up": 0.0})
    for k in range(1, 201):  # 100 s searching: 4 positions logged
        b.step(obs(80 + 8 * k, 1.0, 1.0))
    b.state = "returning"
    first = b.step(obs(3000, 0.0, 0.0, in_nest=True)).request
    assert len(first.batch) == 4 and len(b.log) == 0
    b.step(obs(3001, server_lost=True))  # no answer: keep the batch
    b.state = "returning"
    again = b.step(obs(5000, 0.0, 0.0, in_nest=True)).request
    assert (again.trip, again.batch) == (first.trip, first.batch)
    b.step(obs(5001, reply=reply(again.trip)))
    assert b.log.pending is None


def test_spread_gate_phase_offsets_a_robots_gates_by_its_id():
    sc = Scenario(algorithm="cpfa", robots=8, arena_m=8.0).with_overrides(**{"search.gate_phase": "spread"})
    b = make_brain(sc, 3, np.random.default_rng(0))
    b.step(Observation(3, 0, 0.0, 0.0, 0.0, True, False))
    c = b.step(Observation(3, 1, 0.0, 0.0, 0.0, True, False, reply=ServerReply(3, 1, True)))
    assert c.wake_tick == 3  # its 5 s gate falls on ticks 3, 83, 163 ... (global: 0, 80 ...)
    assert brain().step(obs(0)).wake_tick == 1 and leave_nest(brain())[1].wake_tick == 80


def test_spread_gates_spread_the_time_zero_decisions_over_one_search_gate():
    sc = Scenario(algorithm="gcfa", robots=12, arena_m=8.0).with_overrides(**{"search.gate_phase": "spread"})
    assert sc.start_ticks == 8 and Scenario().start_ticks == 1
    for rid in (0, 5, 11):
        b = make_brain(sc, rid, np.random.default_rng(0))
        c = b.step(obs(0, 1.0, 1.0))  # on the start lattice, outside the nest disc
        if rid % 8 == 0:
            assert c.request is not None
            continue
        assert c.request is None and c.state == "nest" and c.wake_tick == rid % 8
        c = b.step(obs(rid % 8, 1.0, 1.0))
        assert c.request is not None and c.request.want_block


@pytest.mark.parametrize("rule", ["kept", "held"])
def test_an_informed_step_past_the_forage_range_waits_for_ever_only_if_the_brain_keeps_it(rule):
    """The argos body turns and stays for a target past the forage range; CPFA-ARGoS's
    controller then has its own position as its target, at which it is already (held)."""
    b = brain(**{"search.walk": "argos", "search.edge_target": rule, "cpfa.p_give_up": 0.0})
    corner = (HALF - 0.01, HALF - 0.01)
    leave_nest(b, waypoint=corner)
    here, tick = corner, 100
    c = b.step(obs(tick, *here, heading=math.pi / 4, arrived=True))
    while max(map(abs, c.target)) <= HALF:  # the body reaches each step, until one lies past the range
        here, tick = c.target, tick + 8
        c = b.step(obs(tick - tick % 8, *here, heading=math.pi / 4))
    past, steps = c.target, b.informed_steps
    assert b.target == (here if rule == "held" else past)
    c = b.step(obs(tick - tick % 8 + 8, *here, heading=math.pi / 4 - 0.65))  # turned, where it stood
    if rule == "held":
        assert b.informed_steps == steps + 1 and c.target != past
    else:
        assert b.informed_steps == steps and c.target == past
