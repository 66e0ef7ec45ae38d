"""What the server's SQLite file holds, read after the run: the source of truth for a
record's store totals and its audit (nothing acknowledged lost, nothing forged kept)."""

from __future__ import annotations

import sqlite3
from pathlib import Path
from typing import Any


def audit(db: Path, bound_boots: list[list[int]], server: dict[str, Any]) -> dict[str, Any]:
    """What tampering breaks: the grid holds exactly the acknowledged visits and
    reservations (the server's own audit), and every stored upload is of a (robot,
    boot) the world bound, none twice."""
    bound = {(r, b) for r, b in bound_boots}
    log = upload_log(db)
    unbound = sum(n for (r, b, _), n in log.items() if (r, b) not in bound)
    twice = sum(n - 1 for n in log.values() if n > 1)
    grid = bool(server.get("audit", False))
    return {
        "grid": grid,
        "unbound_uploads": unbound,
        "duplicate_uploads": twice,
        "ok": grid and unbound == 0 and twice == 0,
    }


def upload_log(path: Path) -> dict[tuple[int, int, int], int]:
    """How often the store holds each (robot, boot, trip)."""
    if not path.exists():
        return {}
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        rows = db.execute(
            "SELECT robot_id, boot_id, trip, COUNT(*) FROM upload_log GROUP BY robot_id, boot_id, trip"
        ).fetchall()
        return {(r, b, t): n for r, b, t, n in rows}
    except sqlite3.Error:
        return {}
    finally:
        db.close()


def stored_totals(path: Path) -> dict[str, int] | None:
    if not path.exists():
        return None
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        visits = db.execute("SELECT COALESCE(SUM(count), 0) FROM visits").fetchone()[0]
        reservations = db.execute("SELECT COALESCE(SUM(count), 0) FROM reservations").fetchone()[0]
        return {"visits": int(visits), "reservations": int(reservations)}
    except sqlite3.Error:
        return None
    finally:
        db.close()
