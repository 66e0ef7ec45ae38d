"""``forage check-server``: what a researcher runs before trusting a server strategy's results.

Each check runs the strategy for real, paired with a controller that asks for what
strategies answer (GCFA's brain: waypoints and blocks), and gives one row (name,
held, what was seen): it meets the API; two in-process runs give one record; every
kind of request gets a decision a reply can carry; its state stays bounded over a
long trial; a server restarted from its SQLite store mid-trial answers as the one
that never stopped; and a lockstep deployment under the chaos plan (its server killed
and restarted) gives the in-process record.
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from central_server import strategies
from central_server.server import CentralServer
from central_server.sqlite_store import SqliteStore
from experiments.controller_check import CHAOS, Row, collected, known, run_rows, same, small
from experiments.engine import Trial, run_trial
from forage_api import Visit, state_bytes
from protocol.scenario import Scenario, load_fault_plan

STATE_CAP_BYTES = 1 << 20  # a strategy's state, in memory and as stored, at most 1 MiB


def scenario(name: str, algorithm: str = "gcfa", seed: int = 3) -> Scenario:
    return small(algorithm, seed).replace(server=name)


def check_api(sc: Scenario) -> Row:
    s = strategies.check(sc)
    where = "built-in" if s.built_in else (f"{s.dist} {s.version}" if s.dist else s.root or "on the Python path")
    keeps = "keeps state of its own" if callable(getattr(s.cls, "save", None)) else "no state of its own"
    return Row("meets the API", True, f"{s.cls.__module__}.{s.cls.__name__} ({where}), {keeps}")


def check_repeatable(sc: Scenario) -> Row:
    a, b = run_trial(sc), run_trial(sc)
    diff = same(a, b)
    return Row("same seed, same record", not diff, collected(a) if not diff else f"differ in {', '.join(diff)}")


def _requests(sc: Scenario) -> list[list[tuple]]:
    """The batches of (request, truth, now) the server of an in-process trial handled."""
    t, batches = Trial(sc), []
    handle = t.server.handle

    def kept(req, truth, now_s):
        batches.append([(req, truth, now_s)])
        return handle(req, truth, now_s)

    t.server.handle = kept
    while not t.finished:
        t.tick()
    return batches


def check_replies(sc: Scenario) -> Row:
    """A lossy trial's requests, each also asked as every kind of visit: each decision
    is one the server takes (a waypoint in the arena, a block on the grid)."""
    lossy = sc.with_overrides(**{"faults.uploads_loss": 0.3, "faults.assignments_loss": 0.3})
    server = CentralServer(lossy, np.random.default_rng(0))
    asked = 0
    for batch in _requests(lossy):
        server.handle_all(batch)  # a decision a reply cannot carry raises (StrategyError)
        req, _, now_s = batch[0]
        for want_waypoint, want_block, lay in ((1, 0, 0), (0, 1, 0), (1, 1, 1), (0, 0, 1), (0, 0, 0)):
            lay_at = (0.5, -0.5) if lay else None
            visit = Visit(req.robot_id, req.boot_id, req.trip, now_s, (), lay_at, bool(want_waypoint), bool(want_block))
            server._valid(server.strategy.decide(visit, server.grid))
            server.grid.take()
            asked += 1
    return Row("every reply valid", True, f"{asked:,} decisions checked, of 5 kinds a request")


def check_state(sc: Scenario) -> Row:
    """Many resources keep the swarm asking: the strategy's state, in memory and as
    stored, sampled as it runs."""
    long = sc.replace(arena_m=8.0, robots=16, resources=400, time_limit_s=4000.0)
    t, largest, every = Trial(long), 0, round(250 / long.params.world.tick_s)
    saves = callable(getattr(t.server.strategy, "save", None))
    while not t.finished and largest < STATE_CAP_BYTES:
        t.tick()
        if t.world.tick % every == 0:
            stored = len(json.dumps(t.server.strategy.save())) if saves else 0
            largest = max(largest, state_bytes(t.server.strategy), stored)
    requests = t.server.counters["requests"]
    held = largest < STATE_CAP_BYTES and requests > 100
    seen = f"largest {largest:,} B ({'<' if held else 'over'} {STATE_CAP_BYTES:,} B) over {requests:,} requests"
    return Row("bounded state", held, seen if held else "NOT: " + seen)


def check_restart(sc: Scenario) -> Row:
    """A trial's requests to a server that never stops, and to one restarted from its
    store halfway (with a fresh generator: what it draws must come from the store)."""
    batches = _requests(sc)
    with tempfile.TemporaryDirectory(prefix="forage-check-server-") as tmp:
        key = f"{sc.hash()}/{sc.seed}"
        whole = CentralServer(sc, np.random.default_rng(sc.seed), SqliteStore(Path(tmp) / "a.sqlite", key))
        want = [whole.handle_all(b) for b in batches]
        half = len(batches) // 2
        first = CentralServer(sc, np.random.default_rng(sc.seed), SqliteStore(Path(tmp) / "b.sqlite", key))
        got = [first.handle_all(b) for b in batches[:half]]
        first.store.close()
        again = CentralServer(sc, np.random.default_rng(sc.seed + 1), SqliteStore(Path(tmp) / "b.sqlite", key))
        got += [again.handle_all(b) for b in batches[half:]]
        again.store.close()
        whole.store.close()
    differ = next((i for i, (a, b) in enumerate(zip(want, got)) if a != b), None)
    if differ is not None:
        return Row("restart from the store", False, f"request {differ + 1} of {len(batches)} answered otherwise")
    return Row("restart from the store", True, f"{len(batches):,} requests, restarted after {half:,}: the same replies")


def check_lockstep_chaos(sc: Scenario) -> Row:
    from deploy.launcher import Launcher
    from deploy.run import run_deployment

    faulty = load_fault_plan(CHAOS, sc.replace(time_limit_s=800.0))
    expected = run_trial(faulty)
    got = run_deployment(Launcher(faulty))
    diff = same(expected, got)
    restarts = got.get("processes", {}).get("server_restarts", 0)
    held = not diff and restarts == 1
    seen = f"{collected(got)}, the server restarted {restarts} time(s)"
    return Row("lockstep under chaos = in-process", held, seen if held else f"differ in {', '.join(diff) or '-'}")


CHECKS: list[tuple[str, str, Callable[[Scenario], Row]]] = [
    ("api", "meets the API", check_api),
    ("repeatable", "same seed, same record", check_repeatable),
    ("replies", "every reply valid", check_replies),
    ("state", "bounded state", check_state),
    ("restart", "restart from the store", check_restart),
    ("lockstep", "lockstep under chaos = in-process", check_lockstep_chaos),
]


def run_checks(sc: Scenario, skip: tuple[str, ...] = (), report: Callable[[Row, float], None] | None = None):
    """Every check's row in order; a check that raises is a row that did not hold."""
    known(CHECKS, skip)
    return run_rows(CHECKS, lambda name, fn: fn(sc), skip, report)
