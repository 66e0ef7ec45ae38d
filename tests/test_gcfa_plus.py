"""GCFA+: each mechanism is wired and switchable, all of them off is the faithful GCFA,
the sweep really covers a cell, the server's side tiles the arena, and it forages."""

import dataclasses
import functools
import math

import numpy as np
import pytest

from central_server.grid import block_of
from central_server.server import CentralServer
from experiments.engine import run_trial
from protocol.messages import NestTruth, Observation, ServerReply, ServerRequest
from protocol.record import behaviour
from protocol.scenario import PlusParams, Scenario
from robot_agent import cell_search
from robot_agent.lane_sweep import LaneSweep
from robot_agent.registry import make_brain

SWITCHES = [f.name for f in dataclasses.fields(PlusParams) if isinstance(f.default, bool)]
ALL_OFF = {f"plus.{m}": False for m in SWITCHES}
SMALL = Scenario(algorithm="gcfa_plus", robots=6, arena_m=8.0, resources=16)


@pytest.mark.slow
def test_with_every_mechanism_off_it_is_the_faithful_gcfa():
    for seed, dist in ((0, "random"), (3, "clustered")):
        faithful = run_trial(SMALL.replace(algorithm="gcfa", seed=seed, distribution=dist))
        plus = run_trial(SMALL.replace(seed=seed, distribution=dist).with_overrides(**ALL_OFF))
        a, b = behaviour(faithful), behaviour(plus)
        for who in ("algorithm", "overrides", "scenario_hash", "server_strategy"):
            a.pop(who, None), b.pop(who, None)
        assert a == b and a["collected"] == 16


@functools.cache
def _all_on() -> dict:
    return behaviour(run_trial(SMALL.replace(seed=5, time_limit_s=600.0)))


@pytest.mark.slow
@pytest.mark.parametrize("mechanism", SWITCHES)
def test_every_mechanism_changes_what_the_swarm_does(mechanism):
    off = run_trial(SMALL.replace(seed=5, time_limit_s=600.0).with_overrides(**{f"plus.{mechanism}": False}))
    assert _all_on() != behaviour(off), mechanism


def sensed_points(waypoints, arrival, step):
    """Where a body following the waypoints senses: it stops ``arrival`` short of each
    waypoint (the arrival tolerance) and senses every ``step`` metres (every 0.5 s)."""
    pos = np.array(waypoints[0], dtype=float)
    out = [pos.copy()]
    for wp in waypoints[1:]:
        d = np.array(wp) - pos
        dist = float(np.linalg.norm(d))
        if dist <= arrival:
            continue
        end = pos + d * (dist - arrival) / dist
        n = max(1, math.ceil((dist - arrival) / step))
        out += [pos + (end - pos) * k / n for k in range(1, n + 1)]
        pos = end
    return np.array(out)


@pytest.mark.parametrize(
    "bounds",
    [
        (0.0, 0.0, 1.0, 1.0),
        (-6.915, -6.915, -6.0, -6.0),
        (2.0, 3.0, 2.6, 3.35),
        (6.0, 1.0, 6.915, 2.0),
        (-4.0, -6.915, -3.0, -6.0),
    ],
)
@pytest.mark.parametrize("flip", [(False, False), (True, True)])
def test_sweeps_leave_no_point_unsensed_nor_face_a_wall(bounds, flip):
    sc = Scenario(algorithm="gcfa_plus")
    p = sc.params
    reach, half = p.sensing.reach_m, sc.arena_m / 2
    step = p.robot.speed_mps * p.search.gate_s
    b = make_brain(sc, 0, np.random.default_rng(0))
    pos = (bounds[2], bounds[3]) if flip[0] else (bounds[0], bounds[1])  # where it comes from
    rng = np.random.default_rng(0)
    xs = np.linspace(bounds[0], bounds[2], 23)
    ys = np.linspace(bounds[1], bounds[3], 23)
    grid = np.array([(x, y) for x in xs for y in ys])
    forage = half - p.world.forage_margin_m
    # points on an edge between cells are swept by the neighbour's lanes too
    shared = np.zeros(len(grid), dtype=bool)
    for axis, lo, hi in ((0, bounds[0], bounds[2]), (1, bounds[1], bounds[3])):
        for e in (lo, hi):
            if abs(e) < forage:
                shared |= np.abs(grid[:, axis] - e) < 0.07
    ever = np.zeros(len(grid), dtype=bool)
    for sweep in range(6):  # each sweep of the cell draws its own lane shift
        shift = float(rng.uniform(-cell_search.SHIFT, cell_search.SHIFT))
        lanes = b.blocks.search  # the brain's cell search: the lane sweep
        plan = LaneSweep.plan(bounds, b.half, lanes.spacing, pos, shift, lanes.inset, lanes.limit)
        pts = [plan.waypoint()]
        while plan.advance():
            pts.append(plan.waypoint())
        assert len(pts) == plan.legs
        corner = None
        if plan.corner:  # the last leg probes the forage corner; the lanes stay clear of walls
            corner = pts.pop()
            assert corner == (-forage, -forage) and bounds[0] == -6.915
        for q in pts:
            assert half - max(abs(q[0]), abs(q[1])) > p.robot.radius_m + p.sensing.proximity_m
        sensed = sensed_points(pts, cell_search.ARRIVAL_M, step)
        gap = np.min(
            np.abs((grid[:, None, 0] + 1j * grid[:, None, 1]) - (sensed[None, :, 0] + 1j * sensed[None, :, 1])), axis=1
        )
        hit = gap <= reach
        if corner is not None:
            hit |= np.hypot(grid[:, 0] - corner[0], grid[:, 1] - corner[1]) < 0.06
        assert (hit | shared).mean() > 0.97, (sweep, grid[~(hit | shared)])
        ever |= hit
    assert (ever | shared).all(), grid[~(ever | shared)]  # repeated sweeps miss nothing


def obs(tick, x=0.0, y=0.0, **kw):
    return Observation(
        robot_id=0,
        tick=tick,
        x=x,
        y=y,
        heading=0.0,
        in_nest=kw.pop("in_nest", math.hypot(x, y) <= 0.25),
        carrying=False,
        **kw,
    )


def test_a_find_in_the_block_is_followed_by_the_resumed_sweep_not_a_new_block():
    sc = Scenario(algorithm="gcfa_plus", robots=4, arena_m=8.0).with_overrides(
        **{"cpfa.site_fidelity_rate": 50.0}
    )  # the draw would always choose site fidelity
    b = make_brain(sc, 0, np.random.default_rng(0))
    c = b.step(obs(0))
    assert c.request.want_block
    c = b.step(obs(1, reply=ServerReply(0, c.request.trip, True, block=(4, 4))))
    assert c.state == "to_block" and c.sense and c.tolerance_m == cell_search.ARRIVAL_M
    c = b.step(obs(200, *c.target, arrived=True))
    assert c.state == "sweep"
    c = b.step(obs(216, 0.5, 0.3, picked_up=True, density=5))  # a find half way along a lane
    c = b.step(obs(216 + b.survey_ticks, 0.5, 0.3))
    assert c.state == "returning"
    c = b.step(obs(400, 0.1, 0.0))
    assert c.request is not None and not c.request.want_block  # it still has its block
    c = b.step(obs(401, 0.1, 0.0, reply=ServerReply(0, c.request.trip, True)))
    assert c.state == "to_block" and c.target == (0.5, 0.3)  # back to where it found


def test_server_reserves_the_whole_block_and_hands_out_disjoint_blocks_near_the_nest():
    sc = Scenario(algorithm="gcfa_plus")
    server = CentralServer(sc, np.random.default_rng(0))
    blocks = []
    for rid in range(16):
        r = server.handle(ServerRequest(rid, 0, 1, want_block=True), NestTruth(True, 0, 0), 0.0)
        blocks.append(r.block)
    cells = [c for b in blocks for c in block_of(b, 3, sc.grid_n)]
    assert len(cells) == len(set(cells)) == 16 * 9  # no two blocks overlap
    assert server.grid.reservations.sum() == 144 and server.audit()
    first = np.hypot(*(np.array(blocks[0]) + 0.5 - sc.grid_n / 2))
    assert first < 1.0  # the first block is the one around the nest
    # the faithful GCFA in the same spot reserves centres only, anywhere
    faithful = CentralServer(sc.replace(algorithm="gcfa"), np.random.default_rng(0))
    for rid in range(16):
        faithful.handle(ServerRequest(rid, 0, 1, want_block=True), NestTruth(True, 0, 0), 0.0)
    assert faithful.grid.reservations.sum() == 16


def test_each_swept_cell_is_logged_in_its_own_cell():
    sc = Scenario(algorithm="gcfa_plus")
    grid = CentralServer(sc, np.random.default_rng(0)).grid
    b = make_brain(sc, 0, np.random.default_rng(0))
    for cell in ((0, 5), (13, 7), (6, 0), (4, 13), (0, 0), (13, 13), (4, 8)):
        blocks = b.blocks
        blocks.cells, blocks.pos = [cell], (0.0, 0.0)
        assert blocks._next_cell()
        blocks.search.sweep.leg = blocks.search.sweep.legs - 1
        blocks.searching = True
        blocks._next(obs(100, *b.target, arrived=True))
        ((x, y),) = b.log.queue.freeze()
        assert grid.cell_of(x, y) == cell
