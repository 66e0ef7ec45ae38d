"""The durable store: a SQLite file in WAL mode, one transaction per batch of requests.

The server acknowledges a request only after ``commit_all`` returned, so a crash
loses nothing acknowledged; ``load`` rebuilds the grid, the reservations, each
robot's last served request, the pheromone waypoints, the strategy's own state (if
it keeps any) and where the server's random stream had got (so a restarted server
draws what it would have drawn). ``upload_log`` is the ledger the audit reads: one
row per stored batch, with how many visits it added and to which cells. Only
counters, keys, cells and waypoints are kept, never raw positions.
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

from central_server.pheromones import Waypoint
from central_server.store import Change, Served, Snapshot

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS visits (ix INTEGER, iy INTEGER, count INTEGER NOT NULL,
                                   PRIMARY KEY (ix, iy));
CREATE TABLE IF NOT EXISTS reservations (ix INTEGER, iy INTEGER, count INTEGER NOT NULL,
                                         PRIMARY KEY (ix, iy));
CREATE TABLE IF NOT EXISTS served (robot_id INTEGER PRIMARY KEY, boot_id INTEGER NOT NULL,
                                   visit INTEGER NOT NULL, trip INTEGER NOT NULL,
                                   tick INTEGER NOT NULL, earlier_tick INTEGER NOT NULL,
                                   digest INTEGER NOT NULL, reply TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS upload_log (robot_id INTEGER NOT NULL, boot_id INTEGER NOT NULL,
                                       trip INTEGER NOT NULL, visits INTEGER NOT NULL,
                                       cells TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS waypoints (id INTEGER PRIMARY KEY AUTOINCREMENT, x REAL NOT NULL,
                                      y REAL NOT NULL, laid_s REAL NOT NULL);
"""


class StoreMismatch(RuntimeError):
    """The file belongs to another scenario."""


class SqliteStore:
    def __init__(self, path: str | Path, scenario_key: str, max_waypoints: int = 64):
        self.path = str(path)
        self.max_waypoints = max_waypoints
        self.db = sqlite3.connect(self.path, isolation_level=None, check_same_thread=False)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=FULL")  # durable once COMMIT returns
        self.db.executescript(SCHEMA)
        row = self.db.execute("SELECT value FROM meta WHERE key='scenario'").fetchone()
        if row is None:
            self.db.execute("INSERT INTO meta VALUES ('scenario', ?)", (scenario_key,))
        elif row[0] != scenario_key:
            raise StoreMismatch(
                f"{self.path} holds the state of scenario {row[0]}, not {scenario_key}; use a fresh file"
            )

    def load(self) -> Snapshot | None:
        q = self.db.execute
        snap = Snapshot(
            visits={(ix, iy): c for ix, iy, c in q("SELECT ix, iy, count FROM visits")},
            reservations={(ix, iy): c for ix, iy, c in q("SELECT ix, iy, count FROM reservations")},
            served={r: _served(row, reply) for r, *row, reply in q("SELECT * FROM served")},
            waypoints=[Waypoint(x, y, t) for x, y, t in q("SELECT x, y, laid_s FROM waypoints ORDER BY id")],
            rng=next(iter(q("SELECT value FROM meta WHERE key='rng'").fetchone() or ()), None),
            strategy=next(iter(q("SELECT value FROM meta WHERE key='strategy'").fetchone() or ()), None),
        )
        empty = not (snap.visits or snap.reservations or snap.served or snap.waypoints or snap.strategy)
        return None if empty else snap

    def commit_all(self, changes: list[Change]) -> None:
        """One transaction for all of them: one fsync for a burst of requests."""
        db = self.db
        db.execute("BEGIN IMMEDIATE")
        try:
            for change in changes:
                self._write(change)
            rng = [c.rng for c in changes if c.rng is not None]
            if rng:
                db.execute("INSERT OR REPLACE INTO meta VALUES ('rng', ?)", (rng[-1],))
            kept = [c.strategy for c in changes if c.strategy is not None]
            if kept:
                db.execute("INSERT OR REPLACE INTO meta VALUES ('strategy', ?)", (kept[-1],))
            db.execute("COMMIT")
        except BaseException:
            db.execute("ROLLBACK")
            raise

    def _write(self, change: Change) -> None:
        db = self.db
        for ix, iy in change.visits:
            db.execute(
                "INSERT INTO visits VALUES (?, ?, 1) ON CONFLICT(ix, iy) DO UPDATE SET count = count + 1", (ix, iy)
            )
        for ix, iy in change.reservations:
            db.execute(
                "INSERT INTO reservations VALUES (?, ?, 1) ON CONFLICT(ix, iy) DO UPDATE SET count = count + 1",
                (ix, iy),
            )
        if change.served is not None:
            robot, s = change.served
            reply = json.dumps([s.waypoint, s.block, s.fields] if s.fields else [s.waypoint, s.block])
            db.execute(
                "INSERT OR REPLACE INTO served VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (robot, s.boot, s.visit, s.trip, s.tick, s.earlier_tick, s.digest, reply),
            )
        if change.upload is not None:
            # the ledger of stored batches, for the audit: what each (robot, boot) added,
            # where (on disk, never in the server's memory)
            cells = " ".join(f"{ix},{iy}" for ix, iy in change.visits)
            db.execute("INSERT INTO upload_log VALUES (?, ?, ?, ?, ?)", (*change.upload, len(change.visits), cells))
        if change.laid is not None:
            w = change.laid
            db.execute("INSERT INTO waypoints (x, y, laid_s) VALUES (?, ?, ?)", (w.x, w.y, w.laid_s))
            db.execute("DELETE FROM waypoints WHERE id <= (SELECT MAX(id) FROM waypoints) - ?", (self.max_waypoints,))

    def totals(self) -> tuple[int, int]:
        """(visits, reservations) as stored, for audits."""
        v = self.db.execute("SELECT COALESCE(SUM(count), 0) FROM visits").fetchone()[0]
        r = self.db.execute("SELECT COALESCE(SUM(count), 0) FROM reservations").fetchone()[0]
        return int(v), int(r)

    def close(self) -> None:
        self.db.close()


def _served(row, reply: str) -> Served:
    waypoint, block, *fields = json.loads(reply)
    return Served(*row, tuple(waypoint) if waypoint else None, tuple(block) if block else None, *fields)
