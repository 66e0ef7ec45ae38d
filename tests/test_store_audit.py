"""The audit of a run's store against the server's acknowledgements and each robot
boot's own count, on a real SQLite file."""

import sqlite3

import numpy as np

from central_server.server import CentralServer
from central_server.sqlite_store import SqliteStore
from deploy.store_audit import audit, ledger_cells
from protocol.messages import NestTruth, ServerRequest
from protocol.scenario import Scenario

SC = Scenario(algorithm="gcfa", robots=4, arena_m=8.0)


class Everywhere(dict):
    def get(self, cell, default=None):
        return 0


def _store(tmp_path, uploads):
    """A store after these (robot, boot, trip, visit, batch) uploads; the server's own audit."""
    path = tmp_path / "server.sqlite"
    server = CentralServer(SC, np.random.default_rng(0), SqliteStore(path, SC.hash()))
    for robot, boot, trip, visit, batch in uploads:
        reply = server.handle(ServerRequest(robot, boot, trip, batch), NestTruth(True, visit, 0, Everywhere()), 1.0)
        assert reply.acked
    server.store.close()
    return path, {"audit": server.audit()}


def _report(robot, boot, sent, acked):
    return {"robot_id": robot, "boot_id": boot, "sent_visits": sent, "acked_visits": acked}


GENUINE = [(0, 5, 1, 0, ((1.0, 1.0), (2.0, 2.0))), (1, 6, 1, 0, ((-1.0, 1.0),))]
BOUND = [[0, 5], [1, 6]]


def test_a_store_that_holds_what_each_boot_sent_and_had_acknowledged_is_ok(tmp_path):
    path, server = _store(tmp_path, GENUINE)
    got = audit(path, BOUND, server, [_report(0, 5, 2, 2), _report(1, 6, 1, 1)])
    assert got["ok"] and got["stored_visits"] == got["own_acked_visits"] == 3
    assert got["excess_visits"] == {} and got["unverified_boots"] == [] and got["cells"]
    assert ledger_cells(path) == {(5, 5): 1, (6, 6): 1, (3, 5): 1}


def test_one_visit_more_than_its_robot_sent_fails_the_audit_and_is_named(tmp_path):
    # robot 0's credentials upload once more (a new trip on a new visit): the server stored
    # it, but robot 0's own process sent only its first batch
    path, server = _store(tmp_path, [*GENUINE, (0, 5, 2, 1, ((3.0, 3.0),))])
    got = audit(path, BOUND, server, [_report(0, 5, 2, 2), _report(1, 6, 1, 1)])
    assert not got["ok"] and got["excess_visits"] == {"0": 1}
    assert got["grid"] and got["stored_visits"] == 4 and got["own_acked_visits"] == 3


def test_a_visit_acknowledged_to_a_robot_but_not_in_the_store_fails_the_audit(tmp_path):
    path, server = _store(tmp_path, GENUINE)
    got = audit(path, BOUND, server, [_report(0, 5, 3, 3), _report(1, 6, 1, 1)])
    assert not got["ok"] and got["lost_visits"] == {"0": 1} and got["excess_visits"] == {}


def test_a_boot_without_a_result_file_is_unverified_not_failed(tmp_path):
    path, server = _store(tmp_path, GENUINE)
    got = audit(path, BOUND, server, [_report(1, 6, 1, 1)])  # robot 0 was SIGKILLed
    assert got["ok"] and got["unverified_boots"] == [[0, 5]] and got["verified_boots"] == 1


def test_a_cell_changed_behind_the_ledgers_back_fails_the_audit(tmp_path):
    path, server = _store(tmp_path, GENUINE)
    db = sqlite3.connect(path)
    db.execute("UPDATE visits SET count = count + 1 WHERE ix = 3 AND iy = 5")
    db.commit()
    db.close()
    got = audit(path, BOUND, server, [_report(0, 5, 2, 2), _report(1, 6, 1, 1)])
    assert not got["ok"] and not got["cells"] and got["excess_visits"] == {}
