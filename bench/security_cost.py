"""What authentication and access rules cost (figures, not tests).

Interleaved pairs of the same run with security on (the default) and off
(``--insecure``), in alternating order so that the machine's drift falls on both:

1. lockstep, 16 robots, the default scenario: simulated s per wall s, and the world's
   CPU per message (its CPU time while the clock ran, over wakes + answers: the world is
   the router, so it does the access checks);
2. paced 1x at 128 robots, GCFA with spread gates (its start-up burst): the
   wake-to-answer p99, and the machine's busiest quarter second beside it.

Medians with the spread (min-max) over the pairs, and each pair's on/off ratio.

    python bench/security_cost.py [--pairs 5] [--time-limit 3000] [--paced-pairs 2]
                                  [--paced-robots 128] [--paced-s 30]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys

import psutil

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from deploy.launcher import Launcher  # noqa: E402
from deploy.run import run_deployment  # noqa: E402
from protocol.scenario import Scenario  # noqa: E402


class WorldCpu:
    """The world process's CPU seconds from the clock's start to its last sample."""

    def __init__(self):
        self.first = self.last = None

    def __call__(self, launcher: Launcher) -> None:
        if launcher.sim_time() is None or launcher.world.proc.poll() is not None:
            return
        try:
            t = psutil.Process(launcher.world.pid).cpu_times()
        except psutil.Error:
            return
        self.last = t.user + t.system
        if self.first is None:
            self.first = self.last

    @property
    def seconds(self) -> float:
        return (self.last or 0.0) - (self.first or 0.0)


def one(scenario: Scenario, insecure: bool, **kw) -> tuple[dict, float]:
    cpu = WorldCpu()
    rec = run_deployment(Launcher(scenario, insecure=insecure, **kw), on_tick=cpu)
    assert rec["security"]["authentication"] is not insecure
    return rec, cpu.seconds


def spread(values: list[float]) -> str:
    return f"median {statistics.median(values):.3g} (min {min(values):.3g}, max {max(values):.3g})"


def lockstep(pairs: int, time_limit: float) -> None:
    figures = {True: {"speed": [], "cpu_us": []}, False: {"speed": [], "cpu_us": []}}
    ratios = []
    for i in range(pairs):
        order = (False, True) if i % 2 == 0 else (True, False)  # on first, then off first
        got = {}
        for insecure in order:
            rec, cpu = one(Scenario(seed=i, time_limit_s=time_limit), insecure)
            c = rec["counters"]
            speed = rec["sim_time_s"] / rec["wall_s"]
            per_msg = cpu / max(1, c["wakes"] + c["cmds"]) * 1e6
            figures[insecure]["speed"].append(speed)
            figures[insecure]["cpu_us"].append(per_msg)
            got[insecure] = (speed, per_msg)
            print(
                f"  pair {i + 1}, security {'off' if insecure else 'on '}: {speed:5.0f}x real "
                f"time, world CPU {per_msg:5.1f} us a message ({c['wakes'] + c['cmds']:,} "
                f"messages)",
                flush=True,
            )
        ratios.append((got[True][0] / got[False][0], got[False][1] / got[True][1]))
    for insecure, name in ((False, "on "), (True, "off")):
        f = figures[insecure]
        print(f"lockstep, security {name}: speed {spread(f['speed'])}x; world CPU a message {spread(f['cpu_us'])} us")
    print(
        f"cost of security, per pair (off/on speed, on/off CPU a message): "
        f"{', '.join(f'{a:.3f}/{b:.3f}' for a, b in ratios)}; medians "
        f"{statistics.median(a for a, _ in ratios):.3f} and "
        f"{statistics.median(b for _, b in ratios):.3f} (1.10 = 10 % dearer)"
    )


def paced(pairs: int, robots: int, seconds: float) -> None:
    arena = 14.0 * (robots / 16) ** 0.5  # the paper's robot density
    # spread gates, as bench/speed_distributed.py's capacity figures
    sc = Scenario(robots=robots, arena_m=arena, resources=3 * robots, time_limit_s=seconds).with_overrides(
        **{"search.gate_phase": "spread"}
    )
    p99 = {True: [], False: []}
    for i in range(pairs):
        for insecure in (False, True) if i % 2 == 0 else (True, False):
            rec, _ = one(sc, insecure, clock="paced", speed=1.0, lease_ms=2000)
            c = rec["counters"]
            p99[insecure].append(c["latency_p99_ms"])
            print(
                f"  paced 1x, {robots} robots, pair {i + 1}, security "
                f"{'off' if insecure else 'on '}: p99 {c['latency_p99_ms']} ms, machine "
                f"{c.get('machine_busy_peak_pct')} % busy at its busiest 0.25 s, robots lost "
                f"{c.get('deaths', 0)}",
                flush=True,
            )
    print(f"paced 1x, {robots} robots: p99 security on {spread(p99[False])} ms, off {spread(p99[True])} ms")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("--time-limit", type=float, default=3000.0)
    ap.add_argument("--paced-pairs", type=int, default=2)
    ap.add_argument("--paced-robots", type=int, default=128)
    ap.add_argument("--paced-s", type=float, default=30.0)
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores")
    if args.pairs:
        lockstep(args.pairs, args.time_limit)
    if args.paced_pairs:
        paced(args.paced_pairs, args.paced_robots, args.paced_s)


if __name__ == "__main__":
    main()
