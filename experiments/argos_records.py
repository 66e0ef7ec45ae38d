"""ARGoS reference runs as records of our format.

scripts/argos/run.py runs CPFA-ARGoS in ARGoS through our loop functions, which write
each run's delivery times as JSON (``{"resources", "sim_time_s", "delivery_s"}``, and
since they track who carries what, ``deliveries``: ``[time_s, robot, x, y, picked_s]``
each), and
build.sh writes the commits it built from to ``versions.txt`` (``name commit`` lines).
This module turns the two into a record with the fields of ours that ARGoS can give, so
the reference runs are read and reported by the same code as our own, and so a committed
log can be converted again without ARGoS.
"""

from __future__ import annotations

from typing import Any

from protocol.provenance import provenance
from protocol.record import fraction_times
from protocol.scenario import Scenario

HARNESS = "argos"


class LogError(ValueError):
    """An ARGoS log that is not what our loop functions write."""


def versions_of(text: str) -> dict[str, str]:
    """build.sh's versions.txt: one ``name commit`` a line."""
    out = {}
    for line in text.splitlines():
        name, _, commit = line.strip().partition(" ")
        if name:
            out[name] = commit.strip()
    return out


def delivery_times(log: Any, resources: int, time_limit_s: float) -> list[float]:
    """The sorted delivery times of a loop-functions log, checked against its scenario."""
    if not isinstance(log, dict) or not isinstance(log.get("delivery_s"), list):
        raise LogError("expected a mapping with a delivery_s list")
    if log.get("resources") != resources:
        raise LogError(f"the log has {log.get('resources')!r} resources, the scenario {resources}")
    times = []
    for t in log["delivery_s"]:
        if isinstance(t, bool) or not isinstance(t, int | float) or not 0 <= t <= time_limit_s:
            raise LogError(f"delivery time {t!r} is not within 0-{time_limit_s} s")
        times.append(float(t))
    if len(times) > resources:
        raise LogError(f"{len(times)} deliveries of {resources} resources")
    return sorted(times)


def deliveries_of(log: Any, sc: Scenario, times: list[float]) -> list[list] | None:
    """The log's deliveries as our records' ``[time_s, robot, boot, x, y]`` (boot 0: ARGoS
    restarts no brain), checked against its delivery times; None for a log without them."""
    rows = log.get("deliveries")
    if rows is None:
        return None
    if not isinstance(rows, list) or len(rows) != len(times):
        raise LogError(f"deliveries: expected {len(times)} rows, one a delivery")
    half = sc.arena_m / 2
    out = []
    for row in rows:
        ok = (
            isinstance(row, list)
            and len(row) == 5
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in row)
        )
        if not ok or not float(row[1]).is_integer() or not 0 <= row[1] < sc.robots:
            raise LogError(f"deliveries: {row!r} is not [time_s, robot, x, y, picked_s]")
        if abs(row[2]) > half or abs(row[3]) > half or not 0 <= row[4] <= row[0]:
            raise LogError(f"deliveries: {row!r} lies outside the arena or was picked up after it came in")
        out.append([float(row[0]), int(row[1]), 0, round(float(row[2]), 6), round(float(row[3]), 6)])
    if sorted(r[0] for r in out) != times:
        raise LogError("deliveries: their times are not the delivery times")
    return sorted(out)


def record_from_log(
    sc: Scenario,
    log: Any,
    versions: dict[str, str],
    wall_s: float,
    controller: str = "CPFA-ARGoS",
    placed: str | None = None,
) -> dict[str, Any]:
    """One ARGoS run as a record (protocol.record.build_record's fields that ARGoS gives:
    no distances, no counters, no grid); ``controller`` names what ran it
    (scripts/argos/run.py: CPFA-ARGoS's own, or ours with the grid off or on); ``placed``
    is the layout CPFA-ARGoS's generator placed (``world.layout``'s text), when it did."""
    times = delivery_times(log, sc.resources, sc.time_limit_s)
    sim_time_s = log.get("sim_time_s")
    if isinstance(sim_time_s, bool) or not isinstance(sim_time_s, int | float) or sim_time_s < 0:
        raise LogError(f"sim_time_s {sim_time_s!r} is not a time")
    complete = len(times) == sc.resources
    deliveries = deliveries_of(log, sc, times)
    return {
        **sc.to_dict(),
        "scenario_hash": sc.hash(),
        "harness": HARNESS,
        "collected": len(times),
        "completion_time_s": times[-1] if complete else None,
        "censored": not complete,
        "fraction_times_s": fraction_times(times, sc.resources),
        "collection_times_s": times,
        **({"deliveries": deliveries, "collected_by": [d[1] for d in deliveries]} if deliveries is not None else {}),
        "sim_time_s": float(sim_time_s),
        "wall_s": float(wall_s),
        "argos_commit": versions.get("argos3"),
        "argos_version": versions.get("argos3-version"),
        "cpfa_argos_commit": versions.get("cpfa-argos"),
        "argos_controller": controller,
        **({"placed_layout": placed} if placed is not None else {}),
        **provenance(),
    }
