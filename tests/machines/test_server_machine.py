"""The server node's state machine, without a network: requests in, replies out."""

import numpy as np
import pytest

from central_server.machine import Asked, ServerMachine, Upload
from central_server.server import CentralServer
from protocol import codec
from protocol.actions import Publish, Reply, ReplyError
from protocol.keys import Keys
from protocol.messages import NestTruth, ServerRequest
from protocol.scenario import Scenario

KEYS = Keys("t")
SC = Scenario(robots=4, seed=2)


def machine() -> ServerMachine:
    return ServerMachine(CentralServer(SC, np.random.default_rng(0)), KEYS, SC)


def upload(rid, tick, boot=7, trip=1, key_robot=None, query=None) -> Upload:
    req = ServerRequest(robot_id=rid, boot_id=boot, trip=trip, batch=((0.5, 0.5),), want_block=True)
    key = KEYS.upload(rid if key_robot is None else key_robot)
    return Upload(query or f"q{rid}.{tick}", key, codec.encode("request", req, tick=tick))


def tick_end(tick, rows):
    return codec.encode("tick_end", {"tick": tick, "time_s": tick / 16, "requests": rows})


def world_answer(m, query: bytes, tick: int, boot=7, passed_tick=None) -> dict:
    """The world's truth for a truth query: every robot named in the nest, alive, on
    ``boot``, its body in each asked cell at ``passed_tick`` (default: ``tick``)."""
    q = codec.decode("truth_query", query)
    cells = dict(q["cells"])
    last = tick if passed_tick is None else passed_tick
    rows = [(rid, 0.0, 0.0, True, True, boot, 0, [last] * len(cells.get(rid, ()))) for rid in q["robot_ids"]]
    return m.truth(codec.encode("truth", {"tick": tick, "robots": rows}))


def finish(m, query, end, passed_tick=None):
    """The shell's end of a lockstep tick: the cells' truth asked, then the tick finished."""
    passed = {}
    for cells in m.cells_queries(end):
        passed.update(world_answer(m, cells, end["tick"], passed_tick=passed_tick))
    return m.finish_tick(query, end, passed)


def replies(actions, kind=Reply):
    return {a.to: a for a in actions if isinstance(a, kind)}


def test_lockstep_requests_wait_for_their_tick_end_and_are_answered_in_robot_order():
    m = machine()
    for rid in (3, 0, 2):
        assert m.keep(upload(rid, 5), now=0.0) == []
    end = m.tick_end("tq", tick_end(5, [[3, True, 7, 1], [0, True, 7, 1], [2, False, 7, 1]]))
    assert m.has_all(end)
    out = finish(m, "tq", end)
    answered = [a.to for a in out if isinstance(a, Reply)]
    assert answered == ["q0.5", "q2.5", "q3.5", "tq"]  # robot-id order, then the tick's end
    got = {q: codec.decode("reply", a.payload) for q, a in replies(out).items() if q != "tq"}
    assert got["q0.5"]["acked"] and not got["q2.5"]["acked"]  # robot 2 is not in the nest
    assert all(r["deliver_tick"] == 6 for r in got.values())
    assert codec.decode("tick_done", replies(out)["tq"].payload) == {"tick": 5, "handled": 3}


def test_a_request_for_a_tick_already_over_is_stale():
    m = machine()
    finish(m, "tq", m.tick_end("tq", tick_end(5, [])))
    [err] = m.keep(upload(0, 5), now=0.0)
    assert isinstance(err, ReplyError) and err.text.startswith("stale") and m.core.counters["rejected.stale"] == 1


def test_a_newer_request_of_the_same_robot_boot_and_tick_supersedes_the_older():
    m = machine()
    m.keep(upload(1, 3, query="old"), now=0.0)
    [err] = m.keep(upload(1, 3, query="new"), now=0.0)
    assert err.to == "old" and err.text.startswith("superseded")


def test_the_waiting_requests_are_bounded():
    m = machine()
    for i in range(m.max_pending):
        m.keep(upload(0, 10 + i), now=0.0)
    [err] = m.keep(upload(0, 10_000), now=0.0)
    assert err.text.startswith("overloaded") and len(m.pending) == m.max_pending


def test_unannounced_and_wrong_boot_requests_are_refused_at_the_tick_end():
    m = machine()
    m.keep(upload(0, 4), now=0.0)
    m.keep(upload(1, 4, boot=8), now=0.0)  # robot 1 runs boot 7, says the world
    m.keep(upload(2, 9), now=0.0)  # a later tick: still waits
    out = finish(m, "tq", m.tick_end("tq", tick_end(4, [[1, True, 7, 0]])))
    errors = replies(out, ReplyError)
    assert errors["q1.4"].text.startswith("wrong-boot") and errors["q0.4"].text.startswith("unannounced")
    assert "7" not in errors["q1.4"].text  # the live boot is not told
    assert m.core.counters["missing"] == 1 and list(m.pending) == [(2, 7, 9)]
    [old] = m.expire(now=1e9)
    assert old.to == "q2.9" and m.pending == {}


@pytest.mark.parametrize(
    "bad, reason",
    [
        (upload(1, 0, key_robot=2), "impostor"),
        (Upload("q", "swarm/t/server/upload/x", b""), "malformed"),
        (Upload("q", KEYS.upload(0), b"\x00" * 20), "malformed"),
    ],
)
def test_a_bad_request_gets_a_clear_error_and_changes_nothing(bad, reason):
    m = machine()
    got = m.check(bad)
    assert isinstance(got, ReplyError) and m.core.counters["rejected"] == 1
    assert reason in got.text or m.core.counters[f"rejected.{reason}"] == 1
    assert m.pending == {} and not m.core.grid.visits.any()


def test_a_bad_tick_end_is_refused():
    m = machine()
    err = m.tick_end("tq", b"nope")
    assert isinstance(err, ReplyError) and err.to == "tq"


def test_paced_requests_share_one_truth_query_and_the_boot_is_checked_against_it():
    m = machine()
    asked, errors = m.check_all([upload(2, 1), upload(0, 1, boot=9), upload(1, 1, key_robot=3)])
    assert len(asked) == 2 and len(errors) == 1
    [query] = m.truth_queries(asked)
    cell = m.core.grid.cell_of(0.5, 0.5)
    want = {
        "robot_ids": (0, 2),
        "cells": ((0, (cell[0] * m.core.grid.n + cell[1],)), (2, (cell[0] * m.core.grid.n + cell[1],))),
    }
    assert codec.decode("truth_query", query) == want
    out = m.answer_paced(asked, world_answer(m, query, tick=1))
    assert replies(out, ReplyError)["q0.1"].text.startswith("wrong-boot")
    assert "boot 7" not in replies(out, ReplyError)["q0.1"].text
    assert codec.decode("reply", replies(out)["q2.1"].payload)["acked"]


def test_a_request_naming_a_place_its_body_never_passed_is_refused_in_both_clocks():
    m = machine()
    m.keep(upload(1, 4), now=0.0)
    end = m.tick_end("tq", tick_end(4, [[1, True, 7, 2]]))
    got = replies(finish(m, "tq", end, passed_tick=-1))["q1.4"]
    assert codec.decode("reply", got.payload)["error"].startswith("implausible")
    asked, _ = m.check_all([upload(2, 9)])
    [query] = m.truth_queries(asked)
    [err] = m.answer_paced(asked, world_answer(m, query, tick=9, passed_tick=-1))
    assert isinstance(err, Reply) and codec.decode("reply", err.payload)["error"].startswith("implausible")
    assert m.core.counters["rejected.implausible"] == 2 and not m.core.grid.visits.any()


def test_paced_without_truth_a_robot_is_not_in_the_nest():
    m = machine()
    asked, _ = m.check_all([upload(0, 1)])
    [reply] = m.answer_paced(asked, m.truth(None))
    assert not codec.decode("reply", reply.payload)["acked"]
    with pytest.raises(codec.ProtocolError):
        m.truth(b"junk")


def test_the_world_is_gone_only_after_its_grace_period():
    m = machine()
    m.world_seen(False, now=10.0)
    assert not m.world_gone(10.5)
    m.world_seen(False, now=11.0)  # still the first going that counts
    m.world_seen(True, now=12.0)
    assert not m.world_gone(1e6)
    m.world_seen(False, now=20.0)
    assert m.world_gone(1e6)


def test_the_grid_is_published_for_observers():
    m = machine()
    req = codec.as_message(ServerRequest, _fields(0))
    m.answer([(Asked("q", req, 0), NestTruth(True, 0, 0, dict.fromkeys(m.core.cells_to_check(req), 0)))])
    g = m.grid()
    assert isinstance(g, Publish) and g.key == KEYS.grid
    assert sum(codec.decode("grid", g.payload)["visits"]) == 1


def _fields(rid):
    return codec.decode("request", upload(rid, 0).payload)


def test_one_robots_many_requests_cannot_make_the_truth_queries_too_large_for_the_others():
    sc = Scenario(robots=12, arena_m=40.0, seed=2)
    m = ServerMachine(CentralServer(sc, np.random.default_rng(0)), KEYS, sc)

    def far(rid, k, tick):  # 20 positions each in other cells
        batch = tuple((-19.5 + (k * 20 + i) % 39, -19.5 + (k * 20 + i) // 39) for i in range(20))
        req = ServerRequest(robot_id=rid, boot_id=7, trip=k + 1, batch=batch)
        return Upload(f"q{rid}.{k}", KEYS.upload(rid), codec.encode("request", req, tick=tick))

    hostile = [far(rid, k, 1) for rid in range(10) for k in range(60)]  # 60 requests a robot
    asked, _ = m.check_all([*hostile, upload(11, 1)])
    queries = m.truth_queries(asked)
    assert len(queries) > 1  # split: each fits its cap
    rows = [codec.decode("truth_query", q) for q in queries]
    per_robot = {rid: len(cells) for r in rows for rid, cells in r["cells"]}
    assert max(per_robot.values()) <= codec.MAX_CELLS_ASKED and per_robot[11] == 1
    truth = {}
    for q in queries:
        truth.update(world_answer(m, q, tick=1))
    out = m.answer_paced(asked, truth)
    served = codec.decode("reply", next(a for a in out if a.to == "q11.1").payload)
    assert served["acked"]
