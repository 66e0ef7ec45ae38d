"""What a tick costs in machine instructions: this tree against another commit's (figures, not tests).

Wall and CPU times on this VM drift by up to 2x between days and by 10 % between
runs a minute apart; the instructions a trial executes do not. This counts them with
valgrind (``cachegrind --cache-sim=no``, the whole process, every thread) for the
in-process engine on the default scenario (GCFA), once with a short time limit and
once with ``--limit``: the difference is what the ticks between cost, without the
start-up. ``PYTHONHASHSEED=0`` keeps the count the same from run to run.

Besides this tree and ``--base``, two variants of this tree, patched in the measured
process only, say where a difference lies:

* ``judge off``: each brain's ``step()`` called bare, not through ``Judge.ask`` (no
  watch, no memory measure, no check of the answer);
* ``judge off, tick inlined``: also the conductor's door bypassed for one loop
  written out here (the tick without faults: the default scenario has none), the
  shape of the engine before the conductor.

    python bench/instructions.py --base REV [--seeds 1 2] [--limit 400]

Needs valgrind (``apt install valgrind``); fewer instructions is faster, but a
numpy call and a Python bytecode are not the same size in time: a ratio of counts
says where the work went, the wall-clock benches say what it costs.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent
START_S = 10.0  # the short run: start-up and a few ticks

ONE = r"""
import sys
from experiments import engine
from protocol.scenario import Scenario

variant, seed, limit = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
if variant != "plain":
    engine.Judge.ask = lambda self, brain, obs: brain.step(obs)
if variant == "inlined":
    from protocol.exchange import arrival_tick, lost_reply_tick
    from protocol.links import LOST

    def tick(self):
        world, replies, links = self.world, self.replies, self.links
        tick = world.tick
        for rid, obs in self.observations.items():
            if rid in replies and replies[rid][0] <= obs.tick:
                reply = replies.pop(rid)[1]
                obs = obs._replace(server_lost=True) if reply is LOST else obs._replace(reply=reply)
            cmd = self.brains[rid].step(obs)
            world.command(rid, cmd)
            if cmd.request is not None:
                delay = links.decide("uploads", rid)
                if delay is LOST:
                    replies[rid] = (lost_reply_tick(tick), LOST)
                else:
                    self.requests.append((arrival_tick(tick, delay), cmd.request))
        if self.requests:
            self._serve(tick)
        self.observations = {} if self.conductor.ends(tick, world.done) else world.step()

    engine.Trial.tick = tick
engine.run_trial(Scenario(algorithm="gcfa", seed=seed, time_limit_s=limit))
"""


def instructions(tree: Path, variant: str, seed: int, limit: float) -> int:
    env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONHASHSEED": "0"}
    argv = ["valgrind", "--tool=cachegrind", "--cache-sim=no", "--cachegrind-out-file=/dev/null"]
    argv += [sys.executable, "-c", ONE, variant, str(seed), str(limit)]
    out = subprocess.run(argv, cwd=tree, env=env, capture_output=True, text=True, check=False)
    found = re.search(r"I\s+refs:\s+([\d,]+)", out.stderr)
    if out.returncode != 0 or not found:
        raise RuntimeError(f"{variant} run in {tree} failed:\n{out.stderr[-3000:]}")
    return int(found.group(1).replace(",", ""))


def per_tick_work(tree: Path, variant: str, seed: int, limit: float) -> int:
    return instructions(tree, variant, seed, limit) - instructions(tree, variant, seed, START_S)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="the commit to compare with (e.g. HEAD~3)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--limit", type=float, default=400.0, help="simulated seconds of the long run")
    args = ap.parse_args()
    if shutil.which("valgrind") is None:
        sys.exit("bench/instructions.py needs valgrind (apt install valgrind)")
    base = subprocess.run(["git", "rev-parse", args.base], cwd=HERE, capture_output=True, text=True, check=True)
    with tempfile.TemporaryDirectory(prefix="forage-base-") as tmp:
        tree = Path(tmp) / "base"
        subprocess.run(["git", "worktree", "add", "--detach", str(tree), base.stdout.strip()], cwd=HERE, check=True)
        try:
            runs = {
                "base": (tree, "plain"),
                "this": (HERE, "plain"),
                "this, judge off": (HERE, "judge-off"),
                "this, judge off, tick inlined": (HERE, "inlined"),
            }
            span = f"simulated {START_S:g} to {args.limit:g} s"
            print(f"base {base.stdout.strip()[:10]}; GCFA, seeds {args.seeds}, {span}")
            jobs = [(name, s) for name in runs for s in args.seeds]
            with ThreadPoolExecutor(os.cpu_count() or 1) as pool:  # one valgrind a core
                counts = pool.map(lambda job: per_tick_work(*runs[job[0]], job[1], args.limit), jobs)
                got: dict[str, list[int]] = {name: [] for name in runs}
                for (name, _), count in zip(jobs, counts):
                    got[name].append(count)
            for name, counts in got.items():
                ratios = [c / b for c, b in zip(counts, got["base"])]
                each = ", ".join(f"{c / 1e6:,.0f}" for c in counts)
                print(f"{name:30s} {each} M instructions; over base {statistics.median(ratios):.3f}")
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=HERE, check=False)


if __name__ == "__main__":
    main()
