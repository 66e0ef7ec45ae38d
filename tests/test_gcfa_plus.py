"""GCFA+: each mechanism is wired and switchable, all of them off is the faithful GCFA,
the sweep really covers a cell, the server's side tiles the arena, and it forages."""

import dataclasses
import math

import numpy as np
import pytest

from central_server.grid import block_of
from central_server.server import CentralServer
from experiments.engine import run_trial
from experiments.record import behaviour
from protocol.messages import Observation, ServerReply, ServerRequest
from protocol.scenario import PlusParams, Scenario
from robot_agent.registry import make_brain

SWITCHES = [f.name for f in dataclasses.fields(PlusParams) if isinstance(f.default, bool)]
ALL_OFF = {f"plus.{m}": False for m in SWITCHES}
SMALL = Scenario(algorithm="gcfa_plus", robots=6, arena_m=8.0, resources=16)


def test_with_every_mechanism_off_it_is_the_faithful_gcfa():
    for seed, dist in ((0, "random"), (3, "clustered")):
        faithful = run_trial(SMALL.replace(algorithm="gcfa", seed=seed, distribution=dist))
        plus = run_trial(SMALL.replace(seed=seed, distribution=dist).with_overrides(**ALL_OFF))
        a, b = behaviour(faithful), behaviour(plus)
        for who in ("algorithm", "overrides", "scenario_hash"):
            a.pop(who, None), b.pop(who, None)
        assert a == b and a["collected"] == 16


@pytest.mark.parametrize("mechanism", SWITCHES)
def test_every_mechanism_changes_what_the_swarm_does(mechanism):
    on = behaviour(run_trial(SMALL.replace(seed=5)))
    off = behaviour(run_trial(SMALL.replace(seed=5).with_overrides(**{f"plus.{mechanism}": False})))
    assert on != off, mechanism


@pytest.mark.parametrize("distribution", ["random", "clustered", "powerlaw"])
def test_it_collects_everything_and_is_deterministic(distribution):
    sc = Scenario(algorithm="gcfa_plus", distribution=distribution, seed=21)
    a = run_trial(sc)
    assert a["collected"] == 48 and not a["censored"]
    assert behaviour(a) == behaviour(run_trial(sc))


@pytest.mark.parametrize("bounds", [(0.0, 0.0, 1.0, 1.0), (-6.915, -6.915, -6.0, -6.0),
                                    (2.0, 3.0, 2.6, 3.35), (6.0, 1.0, 6.915, 2.0)])
@pytest.mark.parametrize("flip", [(False, False), (True, False), (False, True), (True, True)])
def test_the_lanes_leave_no_point_of_the_cell_out_of_reach_nor_face_a_wall(bounds, flip):
    sc = Scenario(algorithm="gcfa_plus")
    reach, half = sc.params.sensing.reach_m, sc.arena_m / 2
    wall_range = sc.params.robot.radius_m + sc.params.sensing.proximity_m
    b = make_brain(sc, 0, np.random.default_rng(0))
    b.pos = (bounds[2], bounds[3]) if flip[0] else (bounds[0], bounds[1])  # where it comes from
    b._plan(bounds)
    pts = []
    for w in range(b._legs()):
        b.w = w
        pts.append(b._waypoint())
    corner = None
    if b.corner:  # the last leg probes the forage corner; the lanes stay clear of the walls
        corner = pts.pop()
        assert corner == (-sc.arena_m / 2 + 0.085,) * 2 and bounds[0] == -6.915
    for p in pts:
        assert bounds[0] <= p[0] <= bounds[2] and bounds[1] <= p[1] <= bounds[3]
        assert half - max(abs(p[0]), abs(p[1])) > wall_range  # never a wall in range ahead
    path = [np.array(p) for p in pts]

    def gap(q):  # distance from q to the polyline the robot drives
        best = math.inf
        for a, c in zip(path, path[1:]):
            ac, aq = c - a, q - a
            t = 0.0 if not ac.any() else min(max(aq @ ac / (ac @ ac), 0.0), 1.0)
            best = min(best, float(np.linalg.norm(aq - t * ac)))
        return best
    xs = np.linspace(bounds[0], bounds[2], 21)
    ys = np.linspace(bounds[1], bounds[3], 21)
    forage = half - sc.params.world.forage_margin_m

    def shared(q):  # within 6 cm of an edge between cells: the neighbour's lanes reach it too
        return any(abs(c - e) < 0.06 and abs(e) < forage for c, e in
                   ((q[0], bounds[0]), (q[0], bounds[2]), (q[1], bounds[1]), (q[1], bounds[3])))
    out = [(x, y) for x in xs for y in ys if gap(np.array((x, y))) > reach and not shared((x, y))]
    if corner is None:
        assert out == []
    else:  # only the forage corner itself is left to the probe
        assert all(math.dist(q, corner) < 0.06 for q in out), out


def obs(tick, x=0.0, y=0.0, **kw):
    return Observation(robot_id=0, tick=tick, x=x, y=y, heading=0.0,
                       in_nest=kw.pop("in_nest", math.hypot(x, y) <= 0.25), carrying=False, **kw)


def test_a_find_in_the_block_is_followed_by_the_resumed_sweep_not_a_new_block():
    sc = Scenario(algorithm="gcfa_plus", robots=4, arena_m=8.0).with_overrides(
        **{"cpfa.site_fidelity_rate": 50.0})  # the draw would always choose site fidelity
    b = make_brain(sc, 0, np.random.default_rng(0))
    c = b.step(obs(0))
    assert c.request.want_block
    c = b.step(obs(1, reply=ServerReply(0, c.request.trip, True, block=(4, 4))))
    assert c.state == "departing" and c.sense and c.tolerance_m == sc.params.robot.arrival_m
    c = b.step(obs(200, *c.target, arrived=True))
    assert c.state == "sweep"
    c = b.step(obs(216, 0.5, 0.3, picked_up=True, density=5))  # a find half way along a lane
    c = b.step(obs(216 + b.survey_ticks, 0.5, 0.3))
    assert c.state == "returning"
    c = b.step(obs(400, 0.1, 0.0))
    assert c.request is not None and not c.request.want_block  # it still has its block
    c = b.step(obs(401, 0.1, 0.0, reply=ServerReply(0, c.request.trip, True)))
    assert c.state == "departing" and c.target == (0.5, 0.3)  # back to where it found


def test_server_reserves_the_whole_block_and_hands_out_disjoint_blocks_near_the_nest():
    sc = Scenario(algorithm="gcfa_plus")
    server = CentralServer(sc, np.random.default_rng(0))
    blocks = []
    for rid in range(16):
        r = server.handle(ServerRequest(rid, 0, 1, want_block=True), True, 0.0)
        blocks.append(r.block)
    cells = [c for b in blocks for c in block_of(b, 3, sc.grid_n)]
    assert len(cells) == len(set(cells)) == 16 * 9  # no two blocks overlap
    assert server.grid.reservations.sum() == 144 and server.audit()
    first = np.hypot(*(np.array(blocks[0]) + 0.5 - sc.grid_n / 2))
    assert first < 1.0  # the first block is the one around the nest
    # the faithful GCFA in the same spot reserves centres only, anywhere
    faithful = CentralServer(sc.replace(algorithm="gcfa"), np.random.default_rng(0))
    for rid in range(16):
        faithful.handle(ServerRequest(rid, 0, 1, want_block=True), True, 0.0)
    assert faithful.grid.reservations.sum() == 16
