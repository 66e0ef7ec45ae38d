"""The central server core: ``handle(request, truth) -> reply`` over its board, its strategy
and its store (``handle_all`` for several in one commit).

What the server enforces is here; what it decides is its strategy's
(central_server.strategies, forage_api.server). Requests are checked first and a
refused one changes nothing. A robot is served once per nest visit (per boot): a
repeat of the request served gets the reply it got then and changes nothing, any
other request of that visit is refused. An upload's positions must be places the
robot's body passed since its last served request (the world's ``NestTruth`` says
when it last stood in each cell). An upload is acknowledged only after the store has
committed it. A strategy's decision is checked before any reply carries it.

Long because every rule the server enforces is one class's: the decisions are its
strategy's, the board and the store modules of their own.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from central_server.board import Board
from central_server.store import Change, MemoryStore, Served, Store
from central_server.strategies import make_strategy
from forage_api.server import Visit
from protocol import codec
from protocol.messages import NestTruth, ServerReply, ServerRequest
from protocol.scenario import Scenario

# How far an uploaded position may lie from a grid cell its body stood in. A brain reports
# positions the world observed (exact through msgpack); GCFA's queue rounds them to 4
# decimals, 5e-5 m at most: 20 times that still places a point in its own cell or, within
# 1 mm of a border, in either neighbour.
PLAUSIBLE_M = 1e-3


class StrategyError(RuntimeError):
    """A strategy's decision no reply can carry: the run ends, and this says why."""


class Refused(NamedTuple):
    reason: str
    text: str


class CentralServer:
    def __init__(self, scenario: Scenario, rng: np.random.Generator, store: Store | None = None):
        p = scenario.params
        self.scenario = scenario
        self.rng = rng
        self.store = store or MemoryStore()
        self.grid = Board(scenario)
        self.pheromones = self.grid.pheromones
        self.strategy = make_strategy(scenario, rng)
        # a strategy with state of its own beyond the board: stored with every commit
        self._saves = callable(getattr(self.strategy, "save", None)) and callable(getattr(self.strategy, "load", None))
        self._saved: str | None = None  # what the last commit stored of it (JSON)
        self.queue_max = p.gcfa.queue_max
        self.served: dict[int, Served] = {}  # robot -> its last served request: O(robots)
        self.counters: Counter[str] = Counter()
        self._restored = (0, 0)
        self.rng_restored = False
        self._restore()

    def _restore(self) -> None:
        snap = self.store.load()
        if snap is None:
            return
        for (ix, iy), c in snap.visits.items():
            self.grid.visits[ix, iy] = c
        for (ix, iy), c in snap.reservations.items():
            self.grid.reservations[ix, iy] = c
        self.served = dict(snap.served)
        self.pheromones.waypoints = list(snap.waypoints)[-self.pheromones.capacity :]
        self._restored = (int(self.grid.visits.sum()), int(self.grid.reservations.sum()))
        self.rng_restored = self._restore_rng(snap.rng)
        if self._saves and snap.strategy is not None:
            self.strategy.load(json.loads(snap.strategy))
            self._saved = snap.strategy
            self.counters["strategy_restored"] = 1

    def _restore_rng(self, state: str | None) -> bool:
        """The random stream where the last commit left it; False if the file has none
        that this generator takes (then the caller decides)."""
        if state is None:
            return False
        try:
            self.rng.bit_generator.state = json.loads(state)
        except (ValueError, TypeError, KeyError):
            self.counters["rng_state_unreadable"] += 1
            return False
        return True

    def cells_to_check(self, req: ServerRequest) -> tuple[int, ...]:
        """The grid cells the world must say a request's robot passed (``NestTruth.passed``);
        none for a request that is refused before they matter."""
        points = self._positions(req)
        if not points or len(req.batch) > self.queue_max:
            return ()
        if not all(math.isfinite(x) and math.isfinite(y) and self._reachable(x, y) for x, y in points):
            return ()
        xs, ys = np.array(points).T
        return tuple(sorted(set(self._near(xs, ys).ravel().tolist())))

    def _near(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Each point's cells within PLAUSIBLE_M (k x 4 flat indices, repeats where one cell)."""
        t = PLAUSIBLE_M
        return np.column_stack([self.grid.cells_of(xs + dx, ys + dy) for dx in (-t, t) for dy in (-t, t)])

    @staticmethod
    def _positions(req: ServerRequest) -> list[tuple[float, float]]:
        return list(req.batch) + ([req.lay_at] if req.lay_at is not None else [])

    def observed(self) -> dict:
        """What observers are told of the grid and the pheromones (a "grid" message's fields
        but the counters), the same from the server process and the in-process engine."""
        g, ph = self.grid, self.pheromones
        return {
            "n": g.n,
            "cell_m": g.cell_m,
            "visits": g.visits.ravel().tolist(),
            "reservations": g.reservations.ravel().tolist(),
            "waypoints": [[w.x, w.y, w.laid_s] for w in ph.waypoints],
        }

    def handle(self, req: ServerRequest, truth: NestTruth, now_s: float) -> ServerReply:
        return self.handle_all([(req, truth, now_s)])[0]

    def handle_all(self, requests: list[tuple[ServerRequest, NestTruth, float]]) -> list[ServerReply]:
        """(request, the world's truth of its robot, now) in order -> their replies, stored
        in one commit.

        Each request sees the effects of those before it, exactly as one ``handle`` call
        after another would; the store commits them together (one fsync for a burst of
        requests, not one each). If the commit fails, every change of the batch is undone
        and each request gets a store-failed reply, so memory never runs ahead of disk.
        """
        before = (list(self.pheromones.waypoints), dict(self.served), self.rng.bit_generator.state)
        staged: list[tuple[ServerRequest, ServerReply | Change, tuple]] = []
        for req, truth, now_s in requests:
            repeat = self._repeat(req, truth)
            refused = None if repeat else self._check(req, truth)
            if repeat is not None:
                self.counters["uploads.repeat"] += 1
                staged.append((req, repeat, ()))
            elif refused is not None:
                self.counters["rejected"] += 1
                self.counters[f"rejected.{refused.reason}"] += 1
                text = f"{refused.reason}: {refused.text}"
                staged.append((req, ServerReply(robot_id=req.robot_id, trip=req.trip, acked=False, error=text), ()))
            else:
                staged.append((req, *self._apply(req, truth, now_s)))
        changes = [c for _, c, _ in staged if isinstance(c, Change)]
        saved = self._saved
        if changes:  # where the stream (and the strategy's own state) got to, with the batch's last change
            saved = json.dumps(self.strategy.save(), sort_keys=True) if self._saves else None
            changes[-1] = replace(changes[-1], rng=json.dumps(self.rng.bit_generator.state), strategy=saved)
        try:
            if changes:
                self.store.commit_all(changes)
        except Exception as exc:
            self._undo(changes, before)
            failed = f"store-failed: {type(exc).__name__}: {exc}"[:200]
            self.counters["rejected.store-failed"] += len(changes)
            return [
                c
                if isinstance(c, ServerReply)
                else ServerReply(robot_id=r.robot_id, trip=r.trip, acked=False, error=failed)
                for r, c, _ in staged
            ]
        self._saved = saved
        return [c if isinstance(c, ServerReply) else self._acknowledge(r, c, *found) for r, c, found in staged]

    def _undo(self, changes: list[Change], before: tuple) -> None:
        """Memory as the last commit left it: the batch's changes taken back."""
        for change in changes:
            for cell in change.visits:
                self.grid.visits[cell] -= 1
            for cell in change.reservations:
                self.grid.reservations[cell] -= 1
        self.pheromones.waypoints, self.served, self.rng.bit_generator.state = before
        if self._saves:
            self.strategy.load(None if self._saved is None else json.loads(self._saved))

    def _repeat(self, req: ServerRequest, truth: NestTruth) -> ServerReply | None:
        """The reply a repeat of this visit's served request got then (a lost reply's
        retry): it is sent again, and nothing is stored, laid or reserved."""
        s = self.served.get(req.robot_id)
        if s is None or (s.boot, s.visit, s.trip, s.digest) != (req.boot_id, truth.visit, req.trip, _digest(req)):
            return None
        if not truth.in_nest:
            return None
        return ServerReply(req.robot_id, req.trip, True, s.waypoint, s.block, None, s.fields)

    def _apply(self, req: ServerRequest, truth: NestTruth, now_s: float):
        """Apply a valid request in memory: (its Change, (block, waypoint))."""
        upload, visits = None, ()
        if req.batch and self._stored_already(req):  # its reply was lost: resent on a later visit
            self.counters["uploads.duplicate"] += 1
        elif req.batch:
            upload = (req.robot_id, req.boot_id, req.trip)
            visits = tuple(self.grid.cell_of(x, y) for x, y in req.batch)
        self.grid.add_visits(visits)  # the robot's own visits count before it is assigned
        visit = Visit(req.robot_id, req.boot_id, req.trip, now_s, visits, req.lay_at, req.want_waypoint, req.want_block)
        waypoint, block, fields = self._valid(self.strategy.decide(visit, self.grid))
        reserved, laid = self.grid.take()
        earlier = self._earlier_tick(req)
        served = Served(req.boot_id, truth.visit, req.trip, truth.tick, earlier, _digest(req), waypoint, block, fields)
        self.served[req.robot_id] = served
        change = Change(upload=upload, visits=visits, reservations=reserved, laid=laid, served=(req.robot_id, served))
        return change, (block, waypoint, fields)

    def _valid(self, decision) -> tuple:
        """(waypoint, block, fields) of a strategy's decision, which the codec and any
        brain take; anything else is the strategy's fault, said in one line."""
        try:
            waypoint, block, fields = decision
            h = self.scenario.arena_m / 2
            if waypoint is not None:
                x, y = (float(v) for v in waypoint)
                if not (math.isfinite(x) and math.isfinite(y) and -h <= x <= h and -h <= y <= h):
                    raise ValueError(f"waypoint {waypoint} outside the arena")
                waypoint = (x, y)
            if block is not None:
                ix, iy = block
                if not (type(ix) is int and type(iy) is int and 0 <= ix < self.grid.n and 0 <= iy < self.grid.n):
                    raise ValueError(f"block {block} is not a cell of the {self.grid.n} x {self.grid.n} grid")
            fields = dict(codec.REPLY_FIELDS("fields", dict(fields))) if fields else {}
        except (TypeError, ValueError) as exc:
            name = type(self.strategy).__name__
            raise StrategyError(f"server strategy {name}: decide() gave {decision!r}: {exc}") from None
        return waypoint, block, fields

    def _stored_already(self, req: ServerRequest) -> bool:
        s = self.served.get(req.robot_id)
        return s is not None and s.boot == req.boot_id and req.trip == s.trip

    def _acknowledge(self, req: ServerRequest, change: Change, block, waypoint, fields) -> ServerReply:
        """The reply to a request whose change is stored; counted only now."""
        if change.upload is not None:
            self.counters["uploads.accepted"] += 1
            self.counters["visits"] += len(change.visits)
        if change.reservations:
            self.counters["reservations"] += len(change.reservations)  # cells: what the audit adds up
        for name, happened in (("blocks", block), ("waypoints", waypoint), ("laid", change.laid)):
            if happened is not None:
                self.counters[name] += 1
        self.counters["requests"] += 1
        return ServerReply(req.robot_id, req.trip, True, waypoint, block, None, fields)

    def _check(self, req: ServerRequest, truth: NestTruth) -> Refused | None:
        if not 0 <= req.robot_id < self.scenario.robots:
            return Refused("unknown-robot", f"no robot {req.robot_id} in this run")
        if not truth.in_nest:
            return Refused("outside-nest", "uploads and assignments are served only inside the nest")
        if len(req.batch) > self.queue_max:
            return Refused("batch-too-long", f"{len(req.batch)} positions, at most {self.queue_max}")
        for x, y in self._positions(req):
            if not (math.isfinite(x) and math.isfinite(y) and self._reachable(x, y)):
                return Refused("out-of-arena", f"position ({x}, {y}) lies outside the arena")
        return self._check_visit(req, truth) or self._check_plausible(req, truth)

    def _reachable(self, x: float, y: float) -> bool:
        """Whether a body can be at (x, y) (Scenario.reach_m: inside the walls; with none,
        within a cell of the arena's edge). Such a visit counts in the edge cell, as the
        ARGoS harness's GCFA grid counts it (scripts/argos/gcfa/visit_grid.cpp, CellOf).
        Refused, the robot's batch would be resent, and refused, at each of its later nest
        visits."""
        r = self.scenario.reach_m
        return -r <= x <= r and -r <= y <= r

    def _check_visit(self, req: ServerRequest, truth: NestTruth) -> Refused | None:
        """One request served per nest visit and boot, and its trips never go back."""
        s = self.served.get(req.robot_id)
        if s is None or s.boot != req.boot_id:
            return None
        if s.visit == truth.visit:
            return Refused("not-this-visit", f"robot {req.robot_id} was served in this nest visit already")
        if req.trip < s.trip:
            return Refused("duplicate-trip", f"trip {req.trip} of robot {req.robot_id} is older than trip {s.trip}")
        return None

    def _earlier_tick(self, req: ServerRequest) -> int:
        """When this request's robot was last served a trip older than this one's: a batch
        it freezes now may hold positions from then on (GCFA's queue goes on filling while
        a batch whose reply was lost waits to be sent again)."""
        s = self.served.get(req.robot_id)
        if s is None or s.boot != req.boot_id:
            return 0
        return s.earlier_tick if req.trip == s.trip else s.tick

    def _check_plausible(self, req: ServerRequest, truth: NestTruth) -> Refused | None:
        """Every position it would store or lay is a place its body passed in its window:
        a new batch's since the last served request of an older trip than its last one, a
        pheromone's (its find is of this trip) since its last served request; a rebooted
        brain's since its new boot began."""
        s = self.served.get(req.robot_id)
        same_boot = s is not None and s.boot == req.boot_id
        windows = [] if self._stored_already(req) else [(p, s.earlier_tick if same_boot else 0) for p in req.batch]
        if req.lay_at is not None:
            windows.append((req.lay_at, s.tick if same_boot else 0))
        if not windows:
            return None
        xs, ys = np.array([p for p, _ in windows]).T
        last = [max(truth.passed.get(c, -1) for c in row) for row in self._near(xs, ys).tolist()]
        for (point, since), passed in zip(windows, last):
            if passed < since:
                text = f"robot {req.robot_id}'s body did not pass ({point[0]}, {point[1]}) since its last upload"
                return Refused("implausible", text)
        return None

    def audit(self) -> bool:
        """The grid holds exactly the acknowledged visits and reservations of this run
        (plus what was restored from the store at start)."""
        return (
            int(self.grid.visits.sum()) == self._restored[0] + self.counters["visits"]
            and int(self.grid.reservations.sum()) == self._restored[1] + self.counters["reservations"]
        )


def _digest(req: ServerRequest) -> int:
    """The same for the very same request (numbers hash alike in every process), as a
    signed 64-bit integer for the store."""
    return hash(tuple(req)) & (2**63 - 1)
