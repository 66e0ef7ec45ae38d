"""What finding a controller costs a robot process: start time and private memory.

Each sample is a fresh interpreter doing what a robot process does before its first
wake, less the Zenoh session: import the robot node, read the scenario, build its
machine (and so resolve the controller and build the brain). It prints the median
time and private memory (USS) over --runs samples for each tree and algorithm; give
--reference a checkout of another commit to put its figures beside (same run, same
machine).

    python bench/robot_start.py --reference /tmp/old --algorithms gcfa,levy
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

PROBE = """
import json, sys, time
t0 = time.perf_counter()
import robot_agent.node
from protocol.keys import Keys
from protocol.scenario import Scenario
from robot_agent.machine import RobotMachine
if len(sys.argv) > 2:  # the launcher's --controller: the class, found without a lookup
    from robot_agent.registry import preload
    preload(sys.argv[1], sys.argv[2])
RobotMachine(Scenario(algorithm=sys.argv[1]), Keys("bench"), robot_id=3, boot_id=1)
elapsed = time.perf_counter() - t0
import psutil
print(json.dumps({"s": elapsed, "uss": psutil.Process().memory_full_info().uss}))
"""


def sample(tree: Path, algorithm: str, ref: str | None) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    argv = [sys.executable, "-c", PROBE, algorithm, *([ref] if ref else [])]
    out = subprocess.run(argv, env=env, cwd=tree, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def variants(algorithms: list[str]) -> list[tuple[str, str, str | None]]:
    """(label, algorithm, class ref): a plugin both looked up by name and as the launcher
    hands it to its robots (``--controller module:Class``)."""
    from robot_agent.registry import CONTROLLERS, resolve

    out = []
    for alg in algorithms:
        out.append((alg, alg, None))
        if alg not in CONTROLLERS.built_in:
            out.append((f"{alg} (ref)", alg, resolve(alg).ref))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=15)
    ap.add_argument("--algorithms", default="gcfa,levy")
    ap.add_argument("--reference", type=Path, help="a checkout of another commit, measured alongside")
    args = ap.parse_args()
    trees = [("this tree", ROOT)] + ([("reference", args.reference)] if args.reference else [])
    rows: dict[tuple[str, str], list[dict]] = {}
    missing = set()
    sys.path.insert(0, str(ROOT))
    kinds = variants(args.algorithms.split(","))
    for _ in range(args.runs):  # interleaved: a drift of the machine's speed hits both alike
        for label, tree in trees:
            for name, alg, ref in kinds:
                try:
                    got = sample(tree, alg, ref)
                    rows.setdefault((label, name), []).append(got)
                except subprocess.CalledProcessError:
                    missing.add((label, name))  # e.g. a plugin the reference cannot find
    print(f"{'tree':10} {'algorithm':12} {'start ms':>9} {'USS MiB':>8}   (medians of {args.runs})")
    for label, alg in sorted(missing):
        print(f"{label:10} {alg:12} {'-':>9} {'-':>8}   (it cannot build this controller)")
    for (label, alg), got in rows.items():
        ms = statistics.median(g["s"] for g in got) * 1000
        mib = statistics.median(g["uss"] for g in got) / 2**20
        print(f"{label:10} {alg:12} {ms:9.1f} {mib:8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
