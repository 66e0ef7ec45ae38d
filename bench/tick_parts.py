"""Where an in-process tick goes as the swarm grows, and how fast the parts no change to
the engine can touch would let it run (figures, not tests).

Each part of the engine's tick is timed around its call, in the measured process only
(the instances' methods wrapped; the timers' own cost is in the total): the world's
step, and inside it pymunk's (``world/physics.py``: the velocities written, the space
stepped, the positions read) and the observations made for the woken brains; the
wakes, and inside them each brain's own ``step()``; the answers applied; the rest of
the tick (the conductor's door, the engine's loop, the server). The arena grows with
the swarm at the paper's density (14 m for 16 robots), 3 resources a robot, CPFA, a
median over ``--runs`` seeds, in microseconds a tick.

The floor is what stays whatever the engine does around it: the brains' steps (the
algorithm's own Python, which a robot process runs as it is) and pymunk's step. The
last column is the speed-up over this tree that a tick costing only its floor would
give: a bound on what any change to the engine's own code can reach.

    python bench/tick_parts.py [--robots 16,64,256,1024] [--time-limit 300] [--runs 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from experiments.engine import Trial  # noqa: E402
from protocol.scenario import Scenario  # noqa: E402

PARTS = ("tick", "world step", "physics", "observations", "wakes", "brains' steps", "answers applied")


def scenario(robots: int, seed: int, time_limit_s: float) -> Scenario:
    side = 14.0 * (robots / 16) ** 0.5  # the paper's density: 16 robots in 14 m
    return Scenario(algorithm="cpfa", robots=robots, arena_m=side, resources=3 * robots, seed=seed,
                    time_limit_s=time_limit_s)  # fmt: skip


def timed(spent: dict[str, float], obj, name: str, part: str) -> None:
    """``obj.name`` wrapped so that its calls add their wall time to ``spent[part]``."""
    fn = getattr(obj, name)

    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[part] += time.perf_counter() - t

    setattr(obj, name, wrapper)


def one_trial(sc: Scenario) -> dict[str, float]:
    """Microseconds a tick in each part, and the wakes a tick, for one trial."""
    spent = dict.fromkeys(PARTS, 0.0)
    trial = Trial(sc)
    world = trial.world
    timed(spent, world, "step", "world step")
    timed(spent, world.physics, "step", "physics")
    timed(spent, world, "_observe", "observations")
    timed(spent, trial, "_wake", "wakes")
    timed(spent, trial, "_apply", "answers applied")
    for brain in trial.brains:
        timed(spent, brain, "step", "brains' steps")
    t0 = time.perf_counter()
    while not trial.finished:
        trial.tick()
    spent["tick"] = time.perf_counter() - t0
    out = {part: s / world.tick * 1e6 for part, s in spent.items()}
    out["wakes a tick"] = world.tally.wakes / world.tick
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robots", default="16,64,256,1024")
    ap.add_argument("--time-limit", type=float, default=300.0)
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    one_trial(scenario(16, 0, 5.0))  # imports, caches and compiled code loaded before any figure
    print("microseconds a tick (median of the seeds); the floor: the brains' steps and pymunk's")
    print(
        f"{'robots':>6} {'wakes/tick':>10} "
        + " ".join(f"{p:>15}" for p in PARTS)
        + f" {'rest':>8} {'floor':>8} {'floor bound':>11}"
    )
    for n in (int(x) for x in args.robots.split(",")):
        runs = [one_trial(scenario(n, seed, args.time_limit)) for seed in range(1, args.runs + 1)]
        med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        inner = med["world step"] + med["wakes"] + med["answers applied"]
        floor = med["brains' steps"] + med["physics"]
        cells = " ".join(f"{med[p]:>15.1f}" for p in PARTS)
        print(f"{n:>6} {med['wakes a tick']:>10.2f} {cells} {med['tick'] - inner:>8.1f} {floor:>8.1f} "
              f"{med['tick'] / floor:>10.2f}x")  # fmt: skip


if __name__ == "__main__":
    main()
