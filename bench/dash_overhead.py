"""Does an attached dashboard change a run's result or speed? (a figure, not a test)

Runs the same lockstep scenario --runs times without an observer and --runs
times with a real `forage dash` process attaching 1 s in, detaching half way
and attaching again; compares the records (they must be identical) and the
median wall times.

    python bench/dash_overhead.py [--runs 3] [--robots 16] [--time-limit 1500]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from deploy.launcher import Launcher  # noqa: E402
from deploy.run import run_deployment  # noqa: E402
from experiments.engine import run_trial  # noqa: E402
from protocol.record import behaviour  # noqa: E402
from protocol.scenario import Scenario  # noqa: E402


def with_dash(launcher_box):
    state = {"t0": None, "proc": None, "phase": 0}

    def on_tick(launcher):
        now = time.monotonic()
        if state["t0"] is None:
            state["t0"] = now
        age = now - state["t0"]
        if state["phase"] in (0, 2) and age > (1.0 if state["phase"] == 0 else 4.0):
            state["proc"] = subprocess.Popen(
                [sys.executable, "-m", "forage", "dash", "--run-dir", str(launcher.dir)],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                stdin=subprocess.DEVNULL,
            )
            state["phase"] += 1
        elif state["phase"] == 1 and age > 2.5:  # detach half way
            state["proc"].terminate()
            state["proc"].wait()
            state["phase"] = 2
        launcher_box["proc"] = state["proc"]

    return on_tick


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--robots", type=int, default=16)
    ap.add_argument("--time-limit", type=float, default=1500.0)
    args = ap.parse_args()
    sc = Scenario(robots=args.robots, time_limit_s=args.time_limit, seed=1)
    fields = list(behaviour(run_trial(sc)))  # the record's behaviour: what must not change
    plain, watched, records = [], [], []
    for _ in range(args.runs):
        rec = run_deployment(Launcher(sc))
        plain.append(rec["wall_s"])
        records.append({k: rec[k] for k in fields})
        box = {}
        rec = run_deployment(Launcher(sc), on_tick=with_dash(box))
        if box.get("proc") is not None:
            box["proc"].terminate()
            box["proc"].wait()
        watched.append(rec["wall_s"])
        records.append({k: rec[k] for k in fields})
    same = all(r == records[0] for r in records)
    a, b = statistics.median(plain), statistics.median(watched)
    print(
        f"{args.robots} robots, {args.time_limit:.0f} simulated s, lockstep, {args.runs} runs "
        f"each: median wall {a:.2f} s without a dashboard, {b:.2f} s with one attached and "
        f"detached ({(b / a - 1) * 100:+.1f} %); records identical: {same}"
    )
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
