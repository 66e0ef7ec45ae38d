import numpy as np
import pytest

from central_server.pheromones import Pheromones
from central_server.server import PLAUSIBLE_M, CentralServer
from protocol.messages import NestTruth, ServerRequest
from protocol.scenario import Scenario


class Everywhere(dict):
    """A body that stood in every cell at ``tick``."""

    def __init__(self, tick: int):
        super().__init__()
        self.tick = tick

    def get(self, cell, default=None):
        return self.tick


def nest(visit=0, tick=0, in_nest=True, passed=None) -> NestTruth:
    """The world's truth for a robot in the nest at its ``visit``; by default its body has
    passed everywhere just now."""
    return NestTruth(in_nest, visit, tick, Everywhere(tick) if passed is None else passed)


@pytest.fixture
def server():
    return CentralServer(Scenario(robots=4, arena_m=8.0), np.random.default_rng(0))


def upload(robot=0, boot=7, trip=1, batch=((1.0, 1.0), (2.5, -3.0)), **kw):
    return ServerRequest(robot_id=robot, boot_id=boot, trip=trip, batch=batch, **kw)


def test_upload_counts_each_position_in_its_cell(server):
    reply = server.handle(upload(), nest(), 10.0)
    assert reply.acked and reply.error is None
    assert server.grid.visits[5, 5] == 1 and server.grid.visits[6, 1] == 1
    assert server.grid.visits.sum() == 2 and server.audit()


def test_a_repeat_in_the_same_visit_gets_the_reply_it_got_and_changes_nothing(server):
    first = server.handle(upload(lay_at=(1.0, 1.0), want_block=True), nest(visit=3), 10.0)
    before = (server.grid.counts.copy(), list(server.pheromones.waypoints), server.store.commits)
    again = server.handle(upload(lay_at=(1.0, 1.0), want_block=True), nest(visit=3), 11.0)
    assert again == first and again.acked and again.block is not None
    assert np.array_equal(server.grid.counts, before[0]) and server.pheromones.waypoints == before[1]
    assert server.counters["uploads.repeat"] == 1 and server.store.commits == before[2] and server.audit()


def test_one_request_is_served_per_nest_visit(server):
    assert server.handle(upload(want_block=True), nest(visit=3), 10.0).acked
    before = (server.grid.counts.copy(), len(server.pheromones.waypoints))
    for req in (
        upload(trip=2, batch=((2.0, 2.0),)),
        upload(trip=9, lay_at=(3.0, 3.0)),
        upload(trip=1, batch=(), want_block=True, lay_at=(1.0, 1.0)),
    ):
        reply = server.handle(req, nest(visit=3), 11.0)
        assert not reply.acked and reply.error.startswith("not-this-visit")
    assert np.array_equal(server.grid.counts, before[0]) and len(server.pheromones.waypoints) == before[1]
    assert server.counters["rejected.not-this-visit"] == 3
    assert server.handle(upload(trip=2, batch=((2.0, 2.0),)), nest(visit=4), 12.0).acked  # the next visit


def test_a_trip_older_than_the_one_served_is_refused(server):
    assert server.handle(upload(trip=5), nest(visit=1), 10.0).acked
    reply = server.handle(upload(trip=4, batch=((2.0, 2.0),)), nest(visit=2), 20.0)
    assert not reply.acked and reply.error.startswith("duplicate-trip")
    assert server.grid.visits.sum() == 2 and server.counters["rejected.duplicate-trip"] == 1


def test_a_batch_resent_on_a_later_visit_is_counted_once_and_the_visit_is_served(server):
    assert server.handle(upload(), nest(visit=1), 10.0).acked  # its reply lost on the way
    again = server.handle(upload(lay_at=(1.0, 1.0), want_block=True), nest(visit=2), 20.0)
    assert again.acked and again.block is not None and len(server.pheromones.waypoints) == 1
    assert server.grid.visits.sum() == 2 and server.counters["uploads.duplicate"] == 1
    # a new boot of the same robot starts its trips and visits afresh
    assert server.handle(upload(boot=8, trip=1), nest(visit=2), 30.0).acked
    assert server.grid.visits.sum() == 4 and server.audit()


def _passed(server, points, tick):
    """The body stood in the cells of ``points`` at ``tick`` and nowhere else."""
    return {server.grid.cells_of(np.array([x]), np.array([y]))[0]: tick for x, y in points}


def test_a_position_the_body_did_not_pass_is_implausible(server):
    passed = _passed(server, [(1.0, 1.0)], tick=50)
    reply = server.handle(upload(), nest(tick=60, passed=passed), 10.0)  # (2.5, -3.0): never there
    assert not reply.acked and reply.error.startswith("implausible") and "(2.5, -3.0)" in reply.error
    reply = server.handle(upload(batch=(), lay_at=(3.5, 3.5)), nest(tick=60, passed=passed), 10.0)
    assert not reply.acked and reply.error.startswith("implausible")
    assert server.grid.counts.sum() == 0 and not server.pheromones.waypoints
    assert server.counters["rejected.implausible"] == 2
    assert server.handle(upload(batch=((1.0, 1.0), (1.9, 1.2))), nest(tick=60, passed=passed), 10.0).acked


def test_the_tolerance_covers_a_position_rounded_across_a_cell_border(server):
    # the body stood at x = 0.99999 (cell 4 of 8); its queue reported 1.0 (cell 5)
    passed = _passed(server, [(0.99999, 0.5)], tick=5)
    assert server.handle(upload(batch=((1.0, 0.5),)), nest(tick=6, passed=passed), 1.0).acked
    beyond = upload(trip=2, batch=((1.0 + 2 * PLAUSIBLE_M, 0.5),))
    assert server.handle(beyond, nest(visit=1, tick=7, passed=passed), 1.0).error.startswith("implausible")


def test_the_window_is_since_the_last_served_request(server):
    assert server.handle(upload(trip=1, batch=()), nest(visit=1, tick=100), 1.0).acked
    assert server.handle(upload(trip=2, batch=()), nest(visit=2, tick=200), 1.0).acked
    # a pheromone's find is of this trip: since tick 200; a batch may go back to tick 100
    # (GCFA's queue fills on while a batch whose reply was lost waits to be resent)
    old = _passed(server, [(1.0, 1.0)], tick=150)
    assert server.handle(upload(trip=3, batch=(), lay_at=(1.0, 1.0)), nest(3, 300, passed=old), 1.0).error.startswith(
        "implausible"
    )
    assert server.handle(upload(trip=3, batch=((1.0, 1.0),)), nest(visit=4, tick=400, passed=old), 1.0).acked
    older = _passed(server, [(2.0, 2.0)], tick=99)
    assert server.handle(upload(trip=4, batch=((2.0, 2.0),)), nest(5, 500, passed=older), 1.0).error.startswith(
        "implausible"
    )
    # a new boot's window is its own: the world forgot its body's trail at the reboot
    assert server.handle(upload(boot=8, trip=1, batch=((2.0, 2.0),)), nest(5, 500, passed=older), 1.0).acked


def test_without_walls_a_position_just_past_the_edge_counts_in_the_edge_cell_and_one_far_out_is_refused():
    # a body kept in by its targets' forage range overshoots the edge by centimetres; its
    # batch, refused, would come back at every later nest visit
    sc = Scenario(robots=4, arena_m=8.0)
    walled = CentralServer(sc, np.random.default_rng(0))
    bare = CentralServer(sc.with_overrides(**{"world.walls": False}), np.random.default_rng(0))
    just_out = upload(batch=((-4.02, 1.5),))
    assert walled.handle(just_out, nest(), 1.0).error.startswith("out-of-arena")
    passed = _passed(bare, [(-4.02, 1.5)], tick=0)  # (the world's trail clamps it to that cell)
    assert bare.cells_to_check(just_out) and bare.handle(just_out, nest(passed=passed), 1.0).acked
    assert bare.grid.visits[0, 5] == 1 and bare.audit()
    far = upload(trip=2, batch=((-5.5, 1.5),))
    assert bare.handle(far, nest(visit=1), 1.0).error.startswith("out-of-arena")


@pytest.mark.parametrize(
    "req, in_nest, reason",
    [
        (upload(), False, "outside-nest"),
        (upload(robot=99), True, "unknown-robot"),
        (upload(robot=-1), True, "unknown-robot"),
        (upload(batch=((50.0, 0.0),)), True, "out-of-arena"),
        (upload(batch=((float("nan"), 0.0),)), True, "out-of-arena"),
        (upload(batch=((0.0, 0.0),) * 21), True, "batch-too-long"),
        (upload(lay_at=(0.0, 9.0)), True, "out-of-arena"),
    ],
)
def test_bad_requests_get_a_clear_error_and_change_nothing(server, req, in_nest, reason):
    before = (server.grid.counts.copy(), dict(server.served), len(server.pheromones.waypoints))
    reply = server.handle(req, nest(in_nest=in_nest), 5.0)
    assert not reply.acked and reply.error.startswith(reason)
    assert np.array_equal(server.grid.counts, before[0])
    assert server.served == before[1] and len(server.pheromones.waypoints) == before[2]
    assert server.counters[f"rejected.{reason}"] == 1


def test_block_assignment_reserves_its_centre(server):
    reply = server.handle(ServerRequest(0, 1, 1, want_block=True), nest(), 0.0)
    assert reply.block is not None
    assert server.grid.reservations[reply.block] == 1 and server.grid.visits.sum() == 0
    assert server.audit()


def test_pheromone_first_then_block(server):
    server.handle(ServerRequest(1, 1, 1, lay_at=(2.0, 2.0)), nest(), 0.0)
    r = server.handle(ServerRequest(0, 1, 1, want_waypoint=True, want_block=True), nest(), 1.0)
    assert r.waypoint == (2.0, 2.0) and r.block is None


def test_pheromones_decay_and_are_chosen_by_weight():
    ph = Pheromones(decay=0.5, min_weight=0.001, capacity=3)
    ph.lay(1, 1, 0.0)
    assert ph.weight(ph.waypoints[0], 2.0) == pytest.approx(np.exp(-1.0))
    ph.lay(2, 2, 10.0)  # the first has decayed to e^-5 = 0.0067
    rng = np.random.default_rng(0)
    picks = [ph.choose(10.0, rng) for _ in range(2000)]
    share = picks.count((1.0, 1.0)) / len(picks)
    assert 0.0 < share < 0.02  # ~0.0067 / 1.0067
    assert ph.choose(100.0, rng) is None  # all below the minimum weight: removed
    for k in range(5):
        ph.lay(k, k, 200.0)
    assert len(ph.waypoints) == 3  # bounded


def test_a_restarted_server_rebuilds_whole_block_reservations_from_its_sqlite_file(tmp_path):
    from central_server.sqlite_store import SqliteStore

    sc = Scenario(algorithm="gcfa_plus", arena_m=8.0)
    path = tmp_path / "server.sqlite"
    first = CentralServer(sc, np.random.default_rng(0), SqliteStore(path, sc.hash()))
    for rid in range(3):
        assert first.handle(upload(robot=rid, boot=0, trip=1, want_block=True), nest(), 1.0).acked
    assert first.grid.reservations.sum() == 27 and first.audit()
    again = CentralServer(sc, np.random.default_rng(0), SqliteStore(path, sc.hash()))
    assert np.array_equal(again.grid.counts, first.grid.counts) and again.audit()
    # a store that refuses the commit: nothing of the request stays in memory either
    again.store.close()
    before = again.grid.counts.copy()
    reply = again.handle(upload(robot=3, boot=0, trip=1, want_block=True), nest(), 2.0)
    assert not reply.acked and reply.error.startswith("store-failed")
    assert np.array_equal(again.grid.counts, before) and again.audit()


def test_a_batch_gives_the_replies_of_one_request_after_another_in_one_commit(tmp_path):
    from central_server.sqlite_store import SqliteStore

    sc = Scenario(algorithm="gcfa", robots=6, arena_m=8.0)
    reqs = [(upload(robot=r, boot=0, trip=1, want_block=True), nest(), 1.0) for r in range(5)]
    reqs.insert(2, (upload(robot=1, boot=0, trip=1, want_block=True), nest(), 1.0))  # a repeat
    reqs.append((upload(robot=5, boot=0, trip=1), nest(in_nest=False), 1.0))  # outside the nest
    one_by_one = CentralServer(sc, np.random.default_rng(3))
    want = [one_by_one.handle(*r) for r in reqs]
    store = SqliteStore(tmp_path / "s.sqlite", sc.hash())
    batched = CentralServer(sc, np.random.default_rng(3), store)
    assert batched.handle_all(reqs) == want
    assert want[2] == want[1] and batched.counters["uploads.repeat"] == 1
    assert not want[-1].acked and want[-1].error.startswith("outside-nest")
    assert np.array_equal(batched.grid.counts, one_by_one.grid.counts) and batched.audit()
    assert store.totals() == (int(batched.grid.visits.sum()), int(batched.grid.reservations.sum()))


def test_a_batch_the_store_refuses_leaves_nothing_behind(tmp_path):
    from central_server.sqlite_store import SqliteStore

    sc = Scenario(algorithm="gcfa", robots=4, arena_m=8.0)
    store = SqliteStore(tmp_path / "s.sqlite", sc.hash())
    server = CentralServer(sc, np.random.default_rng(0), store)
    assert server.handle(upload(robot=0, boot=0, trip=1, want_block=True), nest(), 1.0).acked
    before = (server.grid.counts.copy(), dict(server.served), dict(server.counters))
    store.close()
    replies = server.handle_all(
        [(upload(robot=r, boot=0, trip=2, want_block=True, lay_at=(1.0, 1.0)), nest(1), 2.0) for r in range(3)]
    )
    assert all(not r.acked and r.error.startswith("store-failed") for r in replies)
    assert np.array_equal(server.grid.counts, before[0]) and server.served == before[1]
    assert not server.pheromones.waypoints and server.audit()
    # nothing of the refused batch reached the file either
    fresh = CentralServer(sc, np.random.default_rng(0), SqliteStore(tmp_path / "s.sqlite", sc.hash()))
    assert fresh.handle(upload(robot=1, boot=0, trip=2), nest(1), 3.0).acked
    assert fresh.counters["uploads.duplicate"] == 0


def test_a_restarted_server_keeps_each_robots_served_request_and_its_reply(tmp_path):
    from central_server.sqlite_store import SqliteStore

    sc = Scenario(algorithm="gcfa", robots=4, arena_m=8.0)
    first = CentralServer(sc, np.random.default_rng(0), SqliteStore(tmp_path / "s.sqlite", sc.hash()))
    got = first.handle(upload(robot=2, boot=5, trip=3, want_block=True), nest(visit=4, tick=90), 1.0)
    again = CentralServer(sc, np.random.default_rng(1), SqliteStore(tmp_path / "s.sqlite", sc.hash()))
    assert again.served == first.served
    assert again.handle(upload(robot=2, boot=5, trip=3, want_block=True), nest(visit=4, tick=91), 2.0) == got
    refused = again.handle(upload(robot=2, boot=5, trip=4), nest(visit=4, tick=92), 2.0)
    assert refused.error.startswith("not-this-visit")


def test_a_restarted_server_draws_on_where_its_random_stream_had_got(tmp_path):
    """GCFA's blocks are drawn among the least-visited ties: a server restarted from its
    file hands out the blocks the one that never stopped would have."""
    from central_server.sqlite_store import SqliteStore

    sc = Scenario(algorithm="gcfa", robots=8, arena_m=14.0)
    asks = [upload(robot=r, boot=0, trip=1, batch=(), want_block=True) for r in range(8)]
    steady = CentralServer(sc, np.random.default_rng(5))
    want = [steady.handle(a, nest(), 1.0).block for a in asks]
    first = CentralServer(sc, np.random.default_rng(5), SqliteStore(tmp_path / "s.sqlite", sc.hash()))
    got = [first.handle(a, nest(), 1.0).block for a in asks[:4]]
    again = CentralServer(sc, np.random.default_rng(99), SqliteStore(tmp_path / "s.sqlite", sc.hash()))
    assert again.rng_restored
    got += [again.handle(a, nest(), 1.0).block for a in asks[4:]]
    assert got == want and len(set(want)) > 1
