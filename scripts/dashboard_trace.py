"""Record the small run that tests/test_dashboard.py renders: a real lockstep deployment
(6 robots, 7 m, 10 resources, seed 5) watched by `forage up`'s monitor, its trace and its
record written to tests/data/dashboard/. The renderer tests read these files and start no
process; regenerate them when the telemetry, grid or process-table messages change.

    python scripts/dashboard_trace.py
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from deploy.launcher import Launcher  # noqa: E402
from deploy.monitor import Monitor  # noqa: E402
from deploy.run import run_deployment  # noqa: E402
from protocol.scenario import Scenario  # noqa: E402

ROOT = os.path.join(os.path.dirname(__file__), "..")
DATA = os.path.join(ROOT, "tests", "data", "dashboard")
SCENARIO = Scenario(robots=6, arena_m=7.0, resources=10, seed=5)


def main() -> int:
    os.makedirs(DATA, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        trace = os.path.join(tmp, "run.trace")
        launcher = Launcher(SCENARIO)
        monitor = Monitor(launcher, dash=False, trace=trace, quiet=True)
        try:
            record = run_deployment(launcher, on_tick=monitor, callback_errors="raise")
        finally:
            monitor.close()
        shutil.copyfile(trace, os.path.join(DATA, "run.trace"))
    with open(os.path.join(DATA, "record.json"), "w") as f:
        json.dump(record, f, indent=1, sort_keys=True)
        f.write("\n")
    size = os.path.getsize(os.path.join(DATA, "run.trace"))
    print(f"wrote tests/data/dashboard/run.trace ({size:,} bytes) and record.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
