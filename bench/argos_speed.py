"""ARGoS's speed beside ours on the same layouts, measured in the same run (figures, not
tests; needs an ARGoS build from scripts/argos/build.sh).

For the first --layouts trials of each distribution of the fidelity sweep, one ARGoS run
(CPFA-ARGoS through our loop functions), one run of our in-process engine and one under
the argos profile, one after the other on the same layout, each on one core: simulated
seconds per wall second, the median per distribution, and ours as a multiple of ARGoS's. The two run the whole trial
(to the last delivery) so each speed is over the same kind of work; the simulated times
differ because the simulators do.

    python bench/argos_speed.py --build ~/argos-build [--layouts 3]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import sys
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from bench.reference import line as reference  # noqa: E402
from experiments.argos_records import versions_of  # noqa: E402
from experiments.sweep import run_one  # noqa: E402
from experiments.sweep_file import load_sweep  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SWEEP = ROOT / "experiments" / "fidelity" / "cpfa_argos.toml"


def _argos_runner():
    """scripts/argos/run.py's run_one (a script, not a package)."""
    spec = importlib.util.spec_from_file_location("argos_run", ROOT / "scripts" / "argos" / "run.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.run_one


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", required=True, type=Path, help="build.sh's BUILD_DIR")
    ap.add_argument("--layouts", type=int, default=3, help="trials per distribution")
    args = ap.parse_args()
    build = args.build.expanduser().resolve()
    versions = versions_of((build / "versions.txt").read_text())
    run_argos = _argos_runner()
    print(reference())
    speeds: dict[str, dict[str, list[float]]] = {}
    for trial in load_sweep(SWEEP).trials():
        if trial.index >= args.layouts:
            continue
        dist = trial.scenario.distribution
        runs = {
            "argos": run_argos(trial.scenario, build, versions),
            "ours": run_one(trial.scenario),
            "profile": run_one(trial.scenario.with_overrides(**{"world.profile": "argos"})),
        }
        got = speeds.setdefault(dist, {k: [] for k in runs})
        for k, rec in runs.items():
            got[k].append(rec["sim_time_s"] / rec["wall_s"])
        print(
            f"{dist} index {trial.index}: "
            + ", ".join(f"{k} {got[k][-1]:.0f} ({rec['sim_time_s']:.0f} simulated s)" for k, rec in runs.items()),
            flush=True,
        )
    print("\n| distribution | layouts | ARGoS | ours | ours / ARGoS | profile | profile / ARGoS |")
    print("|---|---|---|---|---|---|---|")
    for dist, got in speeds.items():
        a, o, f = (statistics.median(got[k]) for k in ("argos", "ours", "profile"))
        print(f"| {dist} | {len(got['argos'])} | {a:.0f} | {o:.0f} | {o / a:.2f} | {f:.0f} | {f / a:.2f} |")
    print(reference())
    return 0


if __name__ == "__main__":
    sys.exit(main())
