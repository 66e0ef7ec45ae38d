"""What a tick costs, beside bare pymunk, and how the cost grows with the swarm (figures,
not tests).

The same-run reference: pymunk stepping the default swarm's bodies alone, through the
world's own physics (world/physics.py: 16 discs of the robots' radius in the walled
14 m arena, their velocities written and positions read each step in one batch call
each), in steps per wall second. Then:

1. in-process, the default scenario (CPFA and GCFA, ``--seeds`` seeds, ``--time-limit``
   simulated s): ticks per wall second, as a ratio to the reference's steps per
   second measured just before each trial (1 would be a tick that costs no more than
   its physics; the median of the pairs' ratios);
2. in-process, 16, 64, 256 and 1,024 robots (CPFA; the arena growing at the paper's
   density, 14 m for 16 robots; 3 resources a robot; ``--curve-s`` simulated s; the
   median of ``--runs`` seeds): robot-seconds per wall second and speed in x real time;
3. lockstep deployments of 16, 32 and 64 robot processes, scaled the same way: speed
   in x real time (``--lockstep ""`` leaves them out).

Medians over the seeds; the reference is measured before and after.

    python bench/cost_curve.py [--seeds 5] [--time-limit 3000] [--curve 16,64,256,1024]
                               [--curve-s 300] [--lockstep 16,32,64] [--runs 3]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from bench.reference import calibration_ms  # noqa: E402
from experiments.engine import run_trial  # noqa: E402
from protocol.scenario import Scenario  # noqa: E402
from world.core import start_lattice  # noqa: E402
from world.physics import Physics  # noqa: E402

REFERENCE_STEPS = 20_000


def pymunk_steps_per_s(repeats: int = 5) -> float:
    """Steps per wall second of the default swarm's bodies alone, median of ``repeats``."""
    sc = Scenario()
    p = sc.params
    rng = np.random.default_rng(0)
    starts = start_lattice(sc.robots, p.robot.start_spacing_m)  # where the world starts them
    rates = []
    for _ in range(repeats):
        physics = Physics(sc.arena_m, p.robot.radius_m, starts)
        heading = rng.uniform(-math.pi, math.pi, sc.robots)
        velocity = p.robot.speed_mps * np.exp(1j * heading)
        t0 = time.perf_counter()
        for _ in range(REFERENCE_STEPS):
            physics.step(velocity, p.world.tick_s)
        rates.append(REFERENCE_STEPS / (time.perf_counter() - t0))
    return statistics.median(rates)


def scaled(robots: int, time_limit_s: float, algorithm: str = "cpfa", seed: int = 0) -> Scenario:
    """``robots`` at the paper's density (16 in 14 m), 3 resources a robot."""
    arena = round(14.0 * math.sqrt(robots / 16), 3)
    return Scenario(
        algorithm=algorithm, robots=robots, arena_m=arena, resources=3 * robots, seed=seed, time_limit_s=time_limit_s
    )


def default_ratio(seeds: int, time_limit: float) -> None:
    """Each trial beside a reference measured just before it: the ratio of each pair,
    so that the machine's drift over the run falls on both."""
    for alg in ("cpfa", "gcfa"):
        rates, ratios = [], []
        for seed in range(seeds):
            reference = pymunk_steps_per_s(repeats=3)
            r = run_trial(Scenario(algorithm=alg, seed=seed, time_limit_s=time_limit))
            rates.append(r["sim_steps"] / r["wall_s"])
            ratios.append(rates[-1] / reference)
        print(
            f"in-process {alg}, default scenario: median {statistics.median(rates):,.0f} ticks a wall second "
            f"over {seeds} seeds (min {min(rates):,.0f}, max {max(rates):,.0f}); "
            f"{statistics.median(ratios):.3f} of the reference (per pair: {', '.join(f'{x:.3f}' for x in ratios)})",
            flush=True,
        )


def curve(counts: list[int], seconds: float, runs: int) -> None:
    for n in counts:
        speeds, walls = [], []
        for seed in range(runs):
            r = run_trial(scaled(n, seconds, seed=seed))
            speeds.append(r["sim_time_s"] / r["wall_s"])
            walls.append(r["wall_s"])
        speed = statistics.median(speeds)
        print(
            f"in-process cpfa, {n} robots in {scaled(n, seconds).arena_m:g} m: median {speed:,.1f}x real time "
            f"over {runs} seeds (min {min(speeds):,.1f}, max {max(speeds):,.1f}), "
            f"{speed * n:,.0f} robot-seconds a wall second (median trial {statistics.median(walls):.1f} s wall)",
            flush=True,
        )


def lockstep(counts: list[int], seconds: float, runs: int) -> None:
    from deploy.launcher import Launcher
    from deploy.run import run_deployment

    for n in counts:
        speeds, stalls = [], 0
        for seed in range(runs):
            rec = run_deployment(Launcher(scaled(n, seconds, seed=seed)))
            speeds.append(rec["sim_time_s"] / rec["wall_s"])
            stalls += rec["counters"].get("stalls", 0)
        print(
            f"lockstep cpfa, {n} robot processes: median {statistics.median(speeds):,.1f}x real time over {runs} "
            f"runs (min {min(speeds):,.1f}, max {max(speeds):,.1f}; {stalls} stalls)",
            flush=True,
        )


def _counts(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x.strip()]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--time-limit", type=float, default=3000.0)
    ap.add_argument("--curve", default="16,64,256,1024")
    ap.add_argument("--curve-s", type=float, default=300.0)
    ap.add_argument("--lockstep", default="16,32,64")
    ap.add_argument("--runs", type=int, default=3, help="seeds of each curve point and lockstep count")
    args = ap.parse_args()
    reference = pymunk_steps_per_s()
    print(
        f"same-run reference: pymunk {reference:,.0f} steps a second (16 bodies); calibration {calibration_ms():.1f} ms"
    )
    default_ratio(args.seeds, args.time_limit)
    curve(_counts(args.curve), args.curve_s, args.runs)
    lockstep(_counts(args.lockstep), args.curve_s, args.runs)
    after = pymunk_steps_per_s()
    print(f"same-run reference after: pymunk {after:,.0f} steps a second; calibration {calibration_ms():.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
