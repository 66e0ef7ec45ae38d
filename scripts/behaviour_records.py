"""The 22-trial behaviour check, run in-process: three algorithms x three distributions x
two seeds on the paper preset; one trial under the chaos fault plan; and the three
algorithms on one clustered layout with the canonical preset, whose pheromones are common
enough that the give-up rule (cpfa.waypoint_after_give_up) shows. With ``--write`` the records go to
tests/data/behaviour_records.json, which tests/test_behaviour.py compares field for
field; write them only when a change of behaviour is meant, and say so in its commit.

    python scripts/behaviour_records.py [--write]
"""

from __future__ import annotations

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from experiments.engine import run_trial  # noqa: E402
from protocol.scenario import Scenario, load_fault_plan  # noqa: E402

ROOT = os.path.join(os.path.dirname(__file__), "..")
DATA = os.path.join(ROOT, "tests", "data", "behaviour_records.json")
BASE = Scenario(robots=8, arena_m=10.0, resources=24)
ALGORITHMS = ("cpfa", "gcfa", "gcfa_plus")


def scenarios() -> list[Scenario]:
    out = [
        BASE.replace(algorithm=a, distribution=d, seed=seed)
        for a in ALGORITHMS
        for d in ("random", "clustered", "powerlaw")
        for seed in (1, 2)
    ]
    chaos = load_fault_plan(
        os.path.join(ROOT, "deploy", "faults", "chaos.toml"), BASE.replace(algorithm="gcfa", seed=3)
    )
    canonical = [BASE.replace(algorithm=a, distribution="clustered", seed=1, preset="canonical") for a in ALGORITHMS]
    return out + [chaos] + canonical


def records() -> list[dict]:
    return [run_trial(sc) for sc in scenarios()]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args()
    recs = records()
    for r in recs:
        print(
            f"{r['algorithm']:9s} {r['distribution']:9s} seed {r['seed']}: collected "
            f"{r['collected']}/{r['resources']}, completion {r['completion_time_s']}"
        )
    if args.write:
        os.makedirs(os.path.dirname(DATA), exist_ok=True)
        with open(DATA, "w") as f:
            json.dump(recs, f, indent=0, sort_keys=True)
            f.write("\n")
        print(f"wrote {os.path.relpath(DATA, ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
