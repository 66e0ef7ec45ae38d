"""The run record: one flat row per trial, the same in both harnesses."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from protocol.provenance import provenance
from protocol.scenario import Scenario


def tenth_thresholds(total: int) -> list[int]:
    """Delivery counts at which each tenth is reached: ceil(k*N/10), k = 1..10, in integers."""
    return [-(-k * total // 10) for k in range(1, 11)]


def fraction_times(delivery_times: list[float], total: int) -> list[float | None]:
    return [delivery_times[n - 1] if n <= len(delivery_times) else None for n in tenth_thresholds(total)]


def build_record(
    scenario: Scenario,
    *,
    delivery_ticks: list[int],
    delivery_robots: list[int],
    delivery_boots: list[int],
    delivery_from: list[complex],
    pickup_ticks: list[int],
    distance_m: float,
    sim_steps: int,
    wall_s: float,
    counters: dict[str, int],
    harness: str,
    oracle_s: float,
    controller: dict[str, Any] | None = None,
    respawn: dict[str, int] | None = None,
    world: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The record of one trial; ``controller``: what a plugin's record carries of it
    (robot_agent.registry; a built-in's record carries nothing more)."""
    dt = scenario.params.world.tick_s
    times = [t * dt for t in delivery_ticks]
    total = scenario.resources
    complete = len(times) == total and respawn is None
    return {
        "algorithm": scenario.algorithm,
        "preset": scenario.preset,
        "seed": scenario.seed,
        "robots": scenario.robots,
        "arena_m": scenario.arena_m,
        "resources": total,
        "distribution": scenario.distribution,
        "cell_m": scenario.cell_m,
        "time_limit_s": scenario.time_limit_s,
        "overrides": dict(scenario.overrides),
        **({"obstacles": [o.to_dict() for o in scenario.obstacles]} if scenario.obstacles else {}),
        **({"boundary": scenario.boundary.to_dict()} if scenario.boundary is not None else {}),
        "scenario_hash": scenario.hash(),
        "harness": harness,
        "collected": len(times),
        "completion_time_s": times[-1] if complete else None,
        "censored": not complete,
        "last_pickup_s": pickup_ticks[-1] * dt if pickup_ticks else None,
        "fraction_times_s": fraction_times(times, total),
        "collection_times_s": times,
        "collected_by": list(delivery_robots),  # the robot of each delivery, in their order
        # each delivery: [time_s, robot, its boot (0: its first), where the resource lay: x, y]
        "deliveries": [
            [t, r, b, round(z.real, 6), round(z.imag, 6)]
            for t, r, b, z in zip(times, delivery_robots, delivery_boots, delivery_from)
        ],
        "distance_m": round(distance_m, 6),
        "oracle_s": round(oracle_s, 6),
        "sim_steps": sim_steps,
        "sim_time_s": sim_steps * dt,
        "wall_s": wall_s,
        "counters": dict(sorted(counters.items())),
        **(rates(scenario, len(times), sim_steps * dt, respawn) if respawn is not None else {}),
        **(world or {}),  # a world hook's fields and the measures over time (world.core)
        **provenance(),
        **(controller or {}),
    }


def rates(scenario: Scenario, deliveries: int, time_s: float, respawn: dict[str, int]) -> dict[str, Any]:
    """A trial whose resources come back runs its time: its measures are rates, and it is
    not censored (it was never to finish)."""
    per_min = deliveries / (time_s / 60) if time_s > 0 else 0.0
    return {
        "censored": False,
        "respawn": scenario.params.world.respawn,
        "deliveries_per_min": round(per_min, 6),
        "deliveries_per_min_per_robot": round(per_min / scenario.robots, 6),
        "respawned": respawn["came_back"],
        "arrivals_dropped": respawn["dropped"],
        "waiting_to_respawn": respawn["waiting"],
    }


# Fields that differ between harnesses by nature (clock and transport), not by behaviour.
NON_BEHAVIOURAL = ("wall_s", "harness", "counters")


def behaviour(record: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in record.items() if k not in NON_BEHAVIOURAL}


def write_json(path: str | None, data: dict[str, Any]) -> None:
    """Write a record atomically (a reader never sees half a file)."""
    if path:
        tmp = Path(str(path) + ".tmp")
        tmp.write_text(json.dumps(data))
        tmp.replace(path)
