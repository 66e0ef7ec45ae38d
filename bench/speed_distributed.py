"""Distributed emulation benchmarks (figures, not tests).

1. lockstep speed: 16 robots on the default scenario, simulated s per wall s
   (target >= 50x on this 2-core machine), median of --runs runs;
2. paced 1x scaling: for growing robot counts, the wake-to-answer latency p50/p99
   and each robot's resident and private memory; the largest count whose p99 (median
   of --paced-runs runs) stays under 50 ms (target >= 256). Per algorithm, because the
   two load the swarm differently in a short run: GCFA robots decide in the nest at
   the start (two wakes and a server round trip each, all within one search gate) and
   then travel to their blocks without a wake for minutes, so its figure is the
   start-up burst's; CPFA robots search within seconds, woken at every 0.5 s gate, so
   its figure is the steady search load. Each run also prints its worst 5-s window,
   how far its ticks fell behind the clock's schedule (the latency starts when a
   tick's wakes go out, so it does not show that), how busy the machine was (at its
   busiest quarter second, in a GCFA run the start-up, and over the run), and how
   many robots it lost (their links' lease ran out): a run that lost any did not
   measure that many robots, so its count does not pass.

    python bench/speed_distributed.py [--runs 3] [--paced-counts 16,64,128,256] [--paced-s 30]
                                      [--paced-runs 3] [--gate-phase spread]
                                      [--paced-algorithms gcfa,cpfa]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from bench.reference import line as reference  # noqa: E402
from deploy.launcher import Launcher  # noqa: E402
from deploy.run import run_deployment  # noqa: E402
from protocol.scenario import Scenario  # noqa: E402


def lockstep(runs: int, time_limit: float) -> None:
    speeds = []
    for seed in range(runs):
        sc = Scenario(seed=seed, time_limit_s=time_limit)
        rec = run_deployment(Launcher(sc))
        speeds.append(rec["sim_time_s"] / rec["wall_s"])
        print(
            f"  lockstep seed {seed}: {rec['sim_time_s']:.0f} sim s in {rec['wall_s']:.1f} s "
            f"= {speeds[-1]:.0f}x, wake->answer p50 {rec['counters']['latency_p50_ms']} ms "
            f"p99 {rec['counters']['latency_p99_ms']} ms",
            flush=True,
        )
    med = statistics.median(speeds)
    print(
        f"lockstep, 16 robots, default scenario: median {med:.0f}x real time over {runs} runs "
        f"({med / 50:.2f} of the 50x target)"
    )


def paced(counts: list[int], seconds: float, gate_phase: str, runs: int, algorithm: str) -> None:
    best = 0
    for n in counts:
        arena = max(14.0, 14.0 * (n / 16) ** 0.5)  # the same robot density as the paper
        sc = Scenario(
            algorithm=algorithm, robots=n, arena_m=min(arena, 200.0), resources=3 * n, time_limit_s=seconds
        ).with_overrides(**{"search.gate_phase": gate_phase})
        p99s, lost = [], 0
        for run in range(runs):
            # a 2 s lease (a lease of 1-2 s declares a frozen process dead quickly): 258 processes starting on 2 cores
            # starve each other's keep-alives for seconds
            rec = run_deployment(Launcher(sc, clock="paced", speed=1.0, lease_ms=2000))
            c, p = rec["counters"], rec["processes"]
            p99s.append(c["latency_p99_ms"])
            lost += c.get("deaths", 0) > 0  # a run that lost robots did not measure n of them
            print(
                f"  paced 1x, {algorithm}, {gate_phase} gates, {n:4d} robots ({sc.arena_m:.0f} m), "
                f"run {run + 1}: {c['wakes']} wakes, {c.get('cmds_self_woken', 0)} answers woken by a "
                f"server reply, wake->answer p50 {c['latency_p50_ms']} ms, "
                f"p99 {c['latency_p99_ms']} ms (taken up by the world's main thread: "
                f"{c.get('latency_handled_p99_ms')} ms; after the first 5 s: "
                f"{c.get('latency_p99_after_5s_ms')} ms; worst 5-s window: "
                f"{c.get('latency_p99_worst_5s_ms')} ms); robot RSS median "
                f"{statistics.median(p['robot_peak_rss_mib']):.1f} MiB, private (USS) median "
                f"{statistics.median(p['robot_peak_uss_mib']):.1f} MiB; stalls "
                f"{c.get('stalls', 0)}, robots lost {c.get('deaths', 0)}, links lost before "
                f"the clock {c.get('startup_drops', 0)}; ticks behind the clock's schedule "
                f"by up to {c.get('tick_lag_max_ms')} ms (p99 {c.get('tick_lag_p99_ms')} ms); "
                f"machine busy {c.get('machine_busy_peak_pct')} % of its "
                f"{c.get('machine_cores')} cores at its busiest quarter second, "
                f"{c.get('machine_busy_pct')} % over the run",
                flush=True,
            )
        med = statistics.median(p99s)
        ok = med < 50.0 and not lost
        best = n if ok else best
        print(
            f"paced 1x, {algorithm}, {n} robots: p99 median {med:.1f} ms over {runs} runs "
            f"(range {min(p99s):.1f}-{max(p99s):.1f}; {lost} runs lost robots) "
            f"{'< 50 ms' if ok else 'not < 50 ms with every robot'}",
            flush=True,
        )
    got = best if best else f"none of those run ({','.join(map(str, counts))})"
    print(f"paced 1x, {algorithm}: largest robot count whose median p99 < 50 ms: {got} (target >= 256)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--time-limit", type=float, default=20_000.0)
    ap.add_argument("--paced-counts", default="16,64,128,256")
    ap.add_argument("--paced-s", type=float, default=30.0, help="simulated (= wall) seconds")
    ap.add_argument("--paced-runs", type=int, default=3, help="runs per robot count (median p99)")
    ap.add_argument("--skip-lockstep", action="store_true")
    ap.add_argument(
        "--gate-phase", choices=("global", "spread"), default="global", help="search.gate_phase of the paced runs"
    )
    ap.add_argument(
        "--paced-algorithms", default="gcfa,cpfa", help="gcfa: the start-up burst; cpfa: the steady search load"
    )
    args = ap.parse_args()
    print(reference(), flush=True)
    if not args.skip_lockstep:
        lockstep(args.runs, args.time_limit)
    for algorithm in [a for a in args.paced_algorithms.split(",") if a]:
        paced(
            [int(n) for n in args.paced_counts.split(",") if n],
            args.paced_s,
            args.gate_phase,
            args.paced_runs,
            algorithm,
        )
    print(reference(), flush=True)  # and after: the machine may have drifted meanwhile
    return 0


if __name__ == "__main__":
    sys.exit(main())
