import numpy as np
import pytest

from central_server.pheromones import Pheromones
from central_server.server import CentralServer
from protocol.messages import ServerRequest
from protocol.scenario import Scenario


@pytest.fixture
def server():
    return CentralServer(Scenario(robots=4, arena_m=8.0), np.random.default_rng(0))


def upload(robot=0, boot=7, trip=1, batch=((1.0, 1.0), (2.5, -3.0)), **kw):
    return ServerRequest(robot_id=robot, boot_id=boot, trip=trip, batch=batch, **kw)


def test_upload_counts_each_position_in_its_cell(server):
    reply = server.handle(upload(), True, 10.0)
    assert reply.acked and reply.error is None
    assert server.grid.visits[5, 5] == 1 and server.grid.visits[6, 1] == 1
    assert server.grid.visits.sum() == 2 and server.audit()


def test_a_repeated_upload_is_acknowledged_again_but_counted_once(server):
    assert server.handle(upload(), True, 10.0).acked
    again = server.handle(upload(), True, 20.0)
    assert again.acked and server.grid.visits.sum() == 2
    assert server.counters["uploads.duplicate"] == 1
    # a new boot of the same robot restarts its trip numbers
    assert server.handle(upload(boot=8, trip=1), True, 30.0).acked
    assert server.grid.visits.sum() == 4 and server.audit()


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
    before = (server.grid.counts.copy(), dict(server.last_upload), len(server.pheromones.waypoints))
    reply = server.handle(req, in_nest, 5.0)
    assert not reply.acked and reply.error.startswith(reason)
    assert np.array_equal(server.grid.counts, before[0])
    assert server.last_upload == before[1] and len(server.pheromones.waypoints) == before[2]
    assert server.counters[f"rejected.{reason}"] == 1


def test_block_assignment_reserves_its_centre(server):
    reply = server.handle(ServerRequest(0, 1, 1, want_block=True), True, 0.0)
    assert reply.block is not None
    assert server.grid.reservations[reply.block] == 1 and server.grid.visits.sum() == 0
    assert server.audit()


def test_pheromone_first_then_block(server):
    server.handle(ServerRequest(1, 1, 1, lay_at=(2.0, 2.0)), True, 0.0)
    r = server.handle(ServerRequest(0, 1, 1, want_waypoint=True, want_block=True), True, 1.0)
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
        assert first.handle(upload(robot=rid, boot=0, trip=1, want_block=True), True, 1.0).acked
    assert first.grid.reservations.sum() == 27 and first.audit()
    again = CentralServer(sc, np.random.default_rng(0), SqliteStore(path, sc.hash()))
    assert np.array_equal(again.grid.counts, first.grid.counts) and again.audit()
    # a store that refuses the commit: nothing of the request stays in memory either
    again.store.close()
    before = again.grid.counts.copy()
    reply = again.handle(upload(robot=3, boot=0, trip=1, want_block=True), True, 2.0)
    assert not reply.acked and reply.error.startswith("store-failed")
    assert np.array_equal(again.grid.counts, before) and again.audit()


def test_a_batch_gives_the_replies_of_one_request_after_another_in_one_commit(tmp_path):
    from central_server.sqlite_store import SqliteStore

    sc = Scenario(algorithm="gcfa", robots=6, arena_m=8.0)
    reqs = [(upload(robot=r, boot=0, trip=1, want_block=True), True, 1.0) for r in range(5)]
    reqs.insert(2, (upload(robot=1, boot=0, trip=1, want_block=True), True, 1.0))  # a repeat
    reqs.append((upload(robot=5, boot=0, trip=1), False, 1.0))  # outside the nest
    one_by_one = CentralServer(sc, np.random.default_rng(3))
    want = [one_by_one.handle(*r) for r in reqs]
    store = SqliteStore(tmp_path / "s.sqlite", sc.hash())
    batched = CentralServer(sc, np.random.default_rng(3), store)
    assert batched.handle_all(reqs) == want
    assert want[2].acked and batched.counters["uploads.duplicate"] == 1
    assert not want[-1].acked and want[-1].error.startswith("outside-nest")
    assert np.array_equal(batched.grid.counts, one_by_one.grid.counts) and batched.audit()
    assert store.totals() == (int(batched.grid.visits.sum()), int(batched.grid.reservations.sum()))


def test_a_batch_the_store_refuses_leaves_nothing_behind(tmp_path):
    from central_server.sqlite_store import SqliteStore

    sc = Scenario(algorithm="gcfa", robots=4, arena_m=8.0)
    store = SqliteStore(tmp_path / "s.sqlite", sc.hash())
    server = CentralServer(sc, np.random.default_rng(0), store)
    assert server.handle(upload(robot=0, boot=0, trip=1, want_block=True), True, 1.0).acked
    before = (server.grid.counts.copy(), dict(server.last_upload), dict(server.counters))
    store.close()
    replies = server.handle_all(
        [(upload(robot=r, boot=0, trip=2, want_block=True, lay_at=(1.0, 1.0)), True, 2.0) for r in range(3)]
    )
    assert all(not r.acked and r.error.startswith("store-failed") for r in replies)
    assert np.array_equal(server.grid.counts, before[0]) and server.last_upload == before[1]
    assert not server.pheromones.waypoints and server.audit()
    # nothing of the refused batch reached the file either
    fresh = CentralServer(sc, np.random.default_rng(0), SqliteStore(tmp_path / "s.sqlite", sc.hash()))
    assert fresh.handle(upload(robot=1, boot=0, trip=2), True, 3.0).acked
    assert fresh.counters["uploads.duplicate"] == 0
