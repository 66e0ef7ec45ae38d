"""Is the in-process fault model right? The same fault configurations in both harnesses.

Link faults (loss, latency) are decided by the same seeded link layer in both, so a
lockstep run should give the in-process record exactly; crashes and outages are real
SIGKILLs in the distributed run, timed by the simulated clock as seen by the
launcher, so there only the medians should agree.

    python scripts/faults_compare.py [--seeds 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from deploy.launcher import Launcher  # noqa: E402
from deploy.run import run_deployment  # noqa: E402
from experiments.engine import run_trial  # noqa: E402
from protocol.scenario import Scenario  # noqa: E402

CONFIGS = {
    "none": {},
    "uploads 50 % lost": {"faults.uploads_loss": 0.5},
    "observations 20 % lost, 0.5 s late": {"faults.observations_loss": 0.2, "faults.observations_latency_s": 0.5},
    "2 robots crash at 200 s": {"faults.crash_robots": 2, "faults.crash_at_s": 200.0},
    "server down 200-500 s": {"faults.server_down_at_s": 200.0, "faults.server_down_s": 300.0},
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    print(f"{'faults':38} {'alg':5} {'in-process median':>18} {'distributed median':>19} {'identical records':>18}")
    for name, faults in CONFIGS.items():
        for alg in ("cpfa", "gcfa"):
            a, b, same = [], [], 0
            for seed in range(args.seeds):
                sc = Scenario(robots=8, arena_m=8.0, resources=12, seed=seed, algorithm=alg).with_overrides(**faults)
                ra, rb = run_trial(sc), run_deployment(Launcher(sc))
                a.append(ra["completion_time_s"] or sc.time_limit_s)
                b.append(rb["completion_time_s"] or sc.time_limit_s)
                same += ra["collection_times_s"] == rb["collection_times_s"]
            print(
                f"{name:38} {alg:5} {statistics.median(a):18.0f} {statistics.median(b):19.0f} {same:>14}/{args.seeds}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
