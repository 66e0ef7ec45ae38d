"""What a change costs: this tree against another commit's, interleaved (figures, not tests).

The other commit is checked out in a temporary directory (``git worktree``); each run
is a process of its own in one tree or the other (the run's children import that tree's
code), pairs alternate which tree goes first, so the machine's drift falls on both:

1. in-process engine, the default scenario, GCFA and CPFA: simulated s per wall s; and
   256 robots (CPFA, the arena grown at the paper's density, 3 resources a robot, 300
   simulated s): robot-seconds per wall second. Each after a one-second trial in the
   same process, whose wall time is shown too (the process's one-off start);
2. lockstep, 16 robots, the default scenario: the world's CPU per message (its CPU time
   while the clock ran, over wakes + answers), and the speed;
3. paced 1x at 128 robots, GCFA with spread gates: the wake-to-answer p99, and the
   machine's busiest quarter second beside it.

Medians with the spread (min-max) over the pairs, and the medians of each pair's ratio
(this tree over the other: 1.10 = 10 % more).

    python bench/against_commit.py --base REV [--pairs 5] [--time-limit 3000]
                                   [--paced-pairs 2] [--paced-robots 128] [--paced-s 30]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

ONE = r"""
import json, sys
from bench.security_cost import WorldCpu  # (in every commit since bench/security_cost.py came)
from deploy.launcher import Launcher
from deploy.run import run_deployment
from experiments.engine import run_trial
from protocol.scenario import Scenario

kind, seed, limit = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
robots, seconds = int(sys.argv[4]), float(sys.argv[5])
if kind.startswith("inprocess"):
    # a one-second trial first: the process's one-off start (imports, compiled code
    # loaded), apart from the trial measured, as in a sweep's worker
    first = run_trial(Scenario(seed=seed, time_limit_s=1.0))["wall_s"]
if kind in ("inprocess", "inprocess-cpfa"):
    r = run_trial(Scenario(algorithm="cpfa" if kind.endswith("cpfa") else "gcfa", seed=seed, time_limit_s=limit))
    print(json.dumps({"speed": r["sim_time_s"] / r["wall_s"], "first_trial_s": first}))
    sys.exit(0)
if kind == "inprocess-256":
    sc = Scenario(algorithm="cpfa", robots=256, arena_m=56.0, resources=768, seed=seed, time_limit_s=300.0)
    r = run_trial(sc)
    print(json.dumps({"robot_s": 256 * r["sim_time_s"] / r["wall_s"], "first_trial_s": first}))
    sys.exit(0)
cpu = WorldCpu()
if kind == "lockstep":
    launcher = Launcher(Scenario(seed=seed, time_limit_s=limit))
else:
    arena = 14.0 * (robots / 16) ** 0.5  # the paper's robot density
    sc = Scenario(robots=robots, arena_m=arena, resources=3 * robots, time_limit_s=seconds)
    sc = sc.with_overrides(**{"search.gate_phase": "spread"})
    launcher = Launcher(sc, clock="paced", speed=1.0, lease_ms=2000)
rec = run_deployment(launcher, on_tick=cpu)
c = rec["counters"]
print(json.dumps({
    "speed": rec["sim_time_s"] / rec["wall_s"],
    "cpu_us": cpu.seconds / max(1, c["wakes"] + c["cmds"]) * 1e6,
    "p99_ms": c.get("latency_p99_ms"),
    "busy_peak_pct": c.get("machine_busy_peak_pct"),
    "deaths": c.get("deaths", 0),
}))
"""


def run_in(tree: Path, kind: str, seed: int, args) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    argv = [sys.executable, "-c", ONE, kind, str(seed), str(args.time_limit), str(args.paced_robots)]
    out = subprocess.run([*argv, str(args.paced_s)], cwd=tree, env=env, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"{kind} run in {tree} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def spread(values: list[float]) -> str:
    return f"median {statistics.median(values):.4g} (min {min(values):.4g}, max {max(values):.4g})"


def compare(kind: str, figure: str, pairs: int, trees: dict[str, Path], args) -> None:
    got: dict[str, list[float]] = {name: [] for name in trees}
    ratios = []
    for i in range(pairs):
        names = list(trees) if i % 2 == 0 else list(trees)[::-1]
        pair = {}
        for name in names:
            fig = run_in(trees[name], kind, i, args)
            pair[name] = fig
            got[name].append(fig[figure])
            print(f"  {kind} pair {i + 1}, {name}: {fig}", flush=True)
        ratios.append(pair["this"][figure] / pair["base"][figure])
    for name in trees:
        print(f"{kind} {figure}, {name}: {spread(got[name])}")
    each = ", ".join(f"{r:.3f}" for r in ratios)
    print(f"{kind} {figure}, this / base per pair: {each}; median {statistics.median(ratios):.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="the commit to compare with (e.g. HEAD~3)")
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("--time-limit", type=float, default=3000.0)
    ap.add_argument("--paced-pairs", type=int, default=2)
    ap.add_argument("--paced-robots", type=int, default=128)
    ap.add_argument("--paced-s", type=float, default=30.0)
    args = ap.parse_args()
    base = subprocess.run(["git", "rev-parse", args.base], cwd=HERE, capture_output=True, text=True, check=True)
    with tempfile.TemporaryDirectory(prefix="forage-base-") as tmp:
        tree = Path(tmp) / "base"
        subprocess.run(["git", "worktree", "add", "--detach", str(tree), base.stdout.strip()], cwd=HERE, check=True)
        try:
            print(f"machine: {os.cpu_count()} cores; this tree {HERE}, base {base.stdout.strip()[:10]}")
            trees = {"this": HERE, "base": tree}
            if args.pairs:
                compare("inprocess", "speed", args.pairs, trees, args)
                compare("inprocess-cpfa", "speed", args.pairs, trees, args)
                compare("inprocess-256", "robot_s", args.pairs, trees, args)
                compare("lockstep", "cpu_us", args.pairs, trees, args)
            if args.paced_pairs:
                compare("paced", "p99_ms", args.paced_pairs, trees, args)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=HERE, check=False)


if __name__ == "__main__":
    main()
