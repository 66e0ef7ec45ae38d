"""What the server's SQLite file holds, read after the run: the source of truth for a
record's store totals and its audit (nothing acknowledged lost, nothing forged kept).

The store's ledger (``upload_log``) says what each (robot, boot) added to which cells;
each robot process's result file says what that boot itself sent and had acknowledged.
"""

from __future__ import annotations

import json
import sqlite3
from collections import Counter
from pathlib import Path
from typing import Any


def audit(db: Path, bound_boots: list[list[int]], server: dict[str, Any], reports: list[dict]) -> dict[str, Any]:
    """What tampering breaks: the grid holds exactly the acknowledged visits and
    reservations (the server's own audit); the store's cells hold exactly its ledger's
    visits; every stored upload is of a (robot, boot) the world bound, none twice; and each
    boot that wrote a result file had acknowledged no more than the ledger holds of it
    (nothing lost) and sent no less (nothing forged). Boots without a result file (killed)
    are listed as unverified."""
    bound = {(r, b) for r, b in bound_boots}
    log = upload_log(db)
    unbound = sum(n for (r, b, _), n in log.items() if (r, b) not in bound)
    twice = sum(n - 1 for n in log.values() if n > 1)
    stored = ledger_visits(db)
    own = {(r["robot_id"], r["boot_id"]): r for r in reports}
    excess, lost = Counter(), Counter()
    for key, n in stored.items():
        report = own.get(key)
        if report is not None:
            excess[key[0]] += max(0, n - report.get("sent_visits", 0))
    for key, report in own.items():
        lost[key[0]] += max(0, report.get("acked_visits", 0) - stored.get(key, 0))
    grid = bool(server.get("audit", False))
    cells = ledger_matches_cells(db)
    excess_visits = {str(r): n for r, n in sorted(excess.items()) if n}
    lost_visits = {str(r): n for r, n in sorted(lost.items()) if n}
    return {
        "grid": grid,
        "cells": cells,
        "unbound_uploads": unbound,
        "duplicate_uploads": twice,
        "stored_visits": sum(stored.values()),
        "own_acked_visits": sum(r.get("acked_visits", 0) for r in own.values()),
        "excess_visits": excess_visits,
        "lost_visits": lost_visits,
        "verified_boots": len(own),
        "unverified_boots": sorted([r, b] for r, b in {k for k in stored} | bound if (r, b) not in own),
        "ok": grid and cells and unbound == 0 and twice == 0 and not excess_visits and not lost_visits,
    }


def robot_reports(*dirs: Path) -> list[dict]:
    """The result files robot processes wrote at exit (one per boot; a SIGKILLed process
    writes none), in the run directories given."""
    reports = []
    for d in dirs:
        for path in sorted(d.glob("robot-*.json")):
            try:
                report = json.loads(path.read_text())
            except (OSError, ValueError):
                continue
            if isinstance(report, dict) and isinstance(report.get("robot_id"), int):
                reports.append(report)
    return reports


ROBOT_COUNTERS = (
    "wakes",
    "reply_wakes",
    "rejected",
    "requests",
    "server_lost",
    "sent_visits",
    "acked_batches",
    "acked_visits",
    "pending_visits",
    "memory_errors",
    "uploads.lost",
    "uploads.late",
)


def brain_faults(reports: list[dict]) -> list[dict]:
    """The judge's verdicts the robot processes wrote (protocol.judge), by tick and robot:
    the record's ``brain_faults``, as the in-process engine lists them."""
    rows = [r["brain_fault"] for r in reports if isinstance(r.get("brain_fault"), dict)]
    return sorted(rows, key=lambda f: (f.get("tick", 0), f.get("robot", 0)))


def robot_counters(reports: list[dict]) -> dict[str, int]:
    """The robots' own counters, summed over their result files."""
    return {k: sum(r.get(k, 0) for r in reports) for k in ROBOT_COUNTERS}


def _read(path: Path, sql: str) -> list[tuple] | None:
    if not path.exists():
        return None
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        return db.execute(sql).fetchall()
    except sqlite3.Error:
        return None
    finally:
        db.close()


def upload_log(path: Path) -> dict[tuple[int, int, int], int]:
    """How often the store holds each (robot, boot, trip)."""
    rows = _read(path, "SELECT robot_id, boot_id, trip, COUNT(*) FROM upload_log GROUP BY robot_id, boot_id, trip")
    return {(r, b, t): n for r, b, t, n in rows or ()}


def ledger_visits(path: Path) -> dict[tuple[int, int], int]:
    """The visits the store's ledger holds of each (robot, boot)."""
    rows = _read(path, "SELECT robot_id, boot_id, SUM(visits) FROM upload_log GROUP BY robot_id, boot_id")
    return {(r, b): int(n) for r, b, n in rows or ()}


def ledger_cells(path: Path) -> Counter:
    """The visits the ledger holds in each cell (ix, iy)."""
    cells: Counter = Counter()
    for (text,) in _read(path, "SELECT cells FROM upload_log") or ():
        cells.update(tuple(map(int, pair.split(","))) for pair in text.split())
    return cells


def ledger_matches_cells(path: Path) -> bool:
    """Whether every cell's visit count is exactly what the ledger's uploads added there."""
    rows = _read(path, "SELECT ix, iy, count FROM visits")
    if rows is None:
        return not path.exists()
    return Counter({(ix, iy): c for ix, iy, c in rows if c}) == ledger_cells(path)


def stored_totals(path: Path) -> dict[str, int] | None:
    rows = _read(
        path, "SELECT (SELECT COALESCE(SUM(count), 0) FROM visits), (SELECT COALESCE(SUM(count), 0) FROM reservations)"
    )
    if rows is None:
        return None
    visits, reservations = rows[0]
    return {"visits": int(visits), "reservations": int(reservations)}


def stored_grid(path: Path, scenario, counters: dict[str, int]) -> dict[str, Any] | None:
    """The run's final grid as a "grid" message's fields, as the store holds it (the
    server's last snapshot on the network may be older: they go at a rate)."""
    import numpy as np

    from central_server.server import CentralServer
    from central_server.sqlite_store import SqliteStore

    if not Path(path).exists():
        return None
    store = SqliteStore(path, scenario.hash() + f"/{scenario.seed}", scenario.params.pheromone.max_waypoints)
    try:
        server = CentralServer(scenario, np.random.default_rng(0), store)  # restored, never asked
        numbers = {k: v for k, v in counters.items() if isinstance(v, int | float) and not isinstance(v, bool)}
        return {**server.observed(), "counters": numbers}
    finally:
        store.close()
