"""In-process engine speed: simulated seconds per wall second on the default scenario.

Runs each algorithm on several seeds, one core, and prints the median speed
(target: >= 1,000x real time) beside the same run's calibration loop
(bench/reference.py): speed x calibration stays put when the machine drifts.

    python bench/speed_inprocess.py [--runs 5] [--time-limit 2000]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from bench.reference import calibration_ms  # noqa: E402
from experiments.engine import run_trial  # noqa: E402
from protocol.scenario import Scenario  # noqa: E402

TARGET = 1000.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--time-limit", type=float, default=20_000.0)
    args = ap.parse_args()
    before = calibration_ms()
    print(f"same-run reference: calibration {before:.1f} ms", flush=True)
    for alg in ("cpfa", "gcfa"):
        speeds, walls = [], []
        for seed in range(args.runs):
            r = run_trial(Scenario(algorithm=alg, seed=seed, time_limit_s=args.time_limit))
            speeds.append(r["sim_time_s"] / r["wall_s"])
            walls.append(r["wall_s"])
        med = statistics.median(speeds)
        print(
            f"{alg}: median {med:,.0f}x real time over {args.runs} runs "
            f"(min {min(speeds):,.0f}, max {max(speeds):,.0f}; median trial {statistics.median(walls):.2f} s wall); "
            f"{med / TARGET:.2f} of the 1,000x target; speed x calibration {med * before / 1e3:,.0f}",
            flush=True,
        )
    print(f"same-run reference after: calibration {calibration_ms():.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
