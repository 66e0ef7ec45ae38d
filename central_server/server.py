"""The central server core: ``handle(request) -> reply`` over grid, pheromones and store
(``handle_all`` for several in one commit).

Requests are checked first and a refused one changes nothing; an upload is
acknowledged only after the store has committed it, and a repeated upload
(same robot, boot and trip) is acknowledged again but counted once.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from central_server.grid import VisitationGrid, block_of, select_block
from central_server.pheromones import Pheromones
from central_server.store import Change, MemoryStore, Store
from protocol.messages import ServerReply, ServerRequest
from protocol.scenario import Scenario


class CentralServer:
    def __init__(self, scenario: Scenario, rng: np.random.Generator, store: Store | None = None):
        p = scenario.params
        self.scenario = scenario
        self.rng = rng
        self.store = store or MemoryStore()
        self.grid = VisitationGrid(scenario.arena_m, scenario.cell_m)
        self.pheromones = Pheromones(p.cpfa.pheromone_decay, p.pheromone.min_weight, p.pheromone.max_waypoints)
        self.block_side = p.gcfa.block_cells
        self.reserve = p.gcfa.reserve_block
        plus = scenario.plus
        self.reserve_all = plus is not None and plus.reserve_all
        self.near_first = plus is not None and plus.near_first
        self.queue_max = p.gcfa.queue_max
        self.last_upload: dict[int, tuple[int, int]] = {}  # robot -> (boot, trip): O(robots)
        self.counters: Counter[str] = Counter()
        self._restored = (0, 0)
        self._restore()

    def _restore(self) -> None:
        snap = self.store.load()
        if snap is None:
            return
        for (ix, iy), c in snap.visits.items():
            self.grid.visits[ix, iy] = c
        for (ix, iy), c in snap.reservations.items():
            self.grid.reservations[ix, iy] = c
        self.last_upload = dict(snap.last_upload)
        self.pheromones.waypoints = list(snap.waypoints)[-self.pheromones.capacity :]
        self._restored = (int(self.grid.visits.sum()), int(self.grid.reservations.sum()))

    def handle(self, req: ServerRequest, in_nest: bool, now_s: float) -> ServerReply:
        return self.handle_all([(req, in_nest, now_s)])[0]

    def handle_all(self, requests: list[tuple[ServerRequest, bool, float]]) -> list[ServerReply]:
        """(request, in the nest, now) in order -> their replies, stored in one commit.

        Each request sees the effects of those before it, exactly as one ``handle`` call
        after another would; the store commits them together (one fsync for a burst of
        requests, not one each). If the commit fails, every change of the batch is undone
        and each request gets a store-failed reply, so memory never runs ahead of disk.
        """
        saved_waypoints = list(self.pheromones.waypoints)
        saved_uploads = dict(self.last_upload)
        staged: list[tuple[ServerRequest, ServerReply | Change, tuple]] = []
        for req, in_nest, now_s in requests:
            error = self._check(req, in_nest)
            if error:
                self.counters["rejected"] += 1
                self.counters[f"rejected.{error.split(':')[0]}"] += 1
                staged.append((req, ServerReply(robot_id=req.robot_id, trip=req.trip, acked=False, error=error), ()))
            else:
                staged.append((req, *self._apply(req, now_s)))
        changes = [c for _, c, _ in staged if isinstance(c, Change)]
        try:
            if changes:
                self.store.commit_all(changes)
        except Exception as exc:
            for change in changes:
                for cell in change.visits:
                    self.grid.visits[cell] -= 1
                for cell in change.reservations:
                    self.grid.reservations[cell] -= 1
            self.pheromones.waypoints = saved_waypoints
            self.last_upload = saved_uploads
            failed = f"store-failed: {type(exc).__name__}: {exc}"[:200]
            self.counters["rejected.store-failed"] += len(changes)
            return [
                c
                if isinstance(c, ServerReply)
                else ServerReply(robot_id=r.robot_id, trip=r.trip, acked=False, error=failed)
                for r, c, _ in staged
            ]
        return [c if isinstance(c, ServerReply) else self._acknowledge(r, c, *found) for r, c, found in staged]

    def _apply(self, req: ServerRequest, now_s: float):
        """Apply a valid request in memory: (its Change, (block, waypoint))."""
        upload, visits = None, ()
        if req.batch:
            seen = self.last_upload.get(req.robot_id)
            if seen is not None and seen[0] == req.boot_id and req.trip <= seen[1]:
                self.counters["uploads.duplicate"] += 1
            else:
                upload = (req.robot_id, req.boot_id, req.trip)
                visits = tuple(self.grid.cell_of(x, y) for x, y in req.batch)
                self.last_upload[req.robot_id] = (req.boot_id, req.trip)
        self.grid.add_visits(visits)  # the robot's own visits count before it is assigned
        laid = None
        if req.lay_at is not None:
            self.pheromones.lay(req.lay_at[0], req.lay_at[1], now_s)
            laid = self.pheromones.waypoints[-1]
        waypoint = self.pheromones.choose(now_s, self.rng) if req.want_waypoint else None
        block, reserved = None, ()
        if req.want_block and waypoint is None:
            block = select_block(self.grid, self.block_side, self.rng, self.near_first)
            if self.reserve_all:
                reserved = block_of(block, self.block_side, self.grid.n)
            elif self.reserve:
                reserved = (block,)
            for cell in reserved:
                self.grid.reservations[cell] += 1
        change = Change(upload=upload, visits=visits, reservations=reserved, laid=laid)
        return change, (block, waypoint)

    def _acknowledge(self, req: ServerRequest, change: Change, block, waypoint) -> ServerReply:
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
        return ServerReply(robot_id=req.robot_id, trip=req.trip, acked=True, waypoint=waypoint, block=block)

    def _check(self, req: ServerRequest, in_nest: bool) -> str | None:
        if not 0 <= req.robot_id < self.scenario.robots:
            return f"unknown-robot: no robot {req.robot_id} in this run"
        if not in_nest:
            return "outside-nest: uploads and assignments are served only inside the nest"
        if len(req.batch) > self.queue_max:
            return f"batch-too-long: {len(req.batch)} positions, at most {self.queue_max}"
        points = list(req.batch) + ([req.lay_at] if req.lay_at is not None else [])
        for x, y in points:
            if not (math.isfinite(x) and math.isfinite(y) and self.grid.inside(x, y)):
                return f"out-of-arena: position ({x}, {y}) lies outside the arena"
        return None

    def audit(self) -> bool:
        """The grid holds exactly the acknowledged visits and reservations of this run
        (plus what was restored from the store at start)."""
        return (
            int(self.grid.visits.sum()) == self._restored[0] + self.counters["visits"]
            and int(self.grid.reservations.sum()) == self._restored[1] + self.counters["reservations"]
        )
