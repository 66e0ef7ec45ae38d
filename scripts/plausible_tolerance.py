"""How close to the body's path genuine uploads are: the in-process engine's honest trials
with the plausibility tolerance set to each value asked, counting the positions the
server refused as implausible (figures, not tests).

    python scripts/plausible_tolerance.py [--seeds 5] [--tolerances 0 0.001]
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import central_server.server as server  # noqa: E402
from experiments.engine import run_trial  # noqa: E402
from protocol.scenario import Scenario  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--tolerances", type=float, nargs="+", default=[0.0, server.PLAUSIBLE_M])
    args = ap.parse_args()
    for tolerance in args.tolerances:
        server.PLAUSIBLE_M = tolerance
        refused = uploads = visits = trials = 0
        for algorithm in ("cpfa", "gcfa", "gcfa_plus"):
            for distribution in ("random", "clustered", "powerlaw"):
                for seed in range(1, args.seeds + 1):
                    c = run_trial(Scenario(algorithm=algorithm, distribution=distribution, seed=seed))["counters"]
                    refused += c.get("rejected.implausible", 0)
                    uploads += c.get("uploads.accepted", 0)
                    visits += c.get("visits", 0)
                    trials += 1
        print(
            f"tolerance {tolerance * 1e3:g} mm: {refused} requests refused as implausible in {trials} trials "
            f"({uploads:,} batches, {visits:,} visits stored)",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
