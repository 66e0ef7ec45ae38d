"""Does the paper's GCFA effect appear in our physics? Paired seeds, both algorithms.

For each distribution on the default scenario (14 m, 16 robots, 48 resources) and
each configuration (the faithful defaults; the three mechanism switches in CONFIGS
below flipped), run CPFA and GCFA on the same seeds and print: median
completion time with a bootstrap CI, the GCFA/CPFA ratio of medians with a
paired bootstrap CI, the median 90->100 % interval, Mann-Whitney p, A12.

    python scripts/paper_effect.py --seeds 100 --workers 2 --out results/paper_effect.csv

Trials already in --out are reused, so the script can be stopped and rerun.
"""

from __future__ import annotations

import argparse
import csv
import json
import multiprocessing as mp
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from experiments import stats  # noqa: E402
from experiments.engine import run_trial  # noqa: E402
from protocol.scenario import Scenario  # noqa: E402

CONFIGS = {
    "faithful": {},
    # the point-robot model's three switches; search.arrival_m = 0.224 is already our default
    "switches": {"gcfa.spiral_give_up": False, "sensing.detect_while_travelling": True, "search.arrival_m": 0.224},
    "arrival_0.05": {"search.arrival_m": 0.05},
}
FIELDS = [
    "config",
    "distribution",
    "algorithm",
    "seed",
    "completion_time_s",
    "censored",
    "t90_s",
    "t80_s",
    "t100_s",
    "collected",
    "wall_s",
]


def one(job):
    config, dist, alg, seed = job
    sc = Scenario(algorithm=alg, distribution=dist, seed=seed).with_overrides(**CONFIGS[config])
    r = run_trial(sc)
    ft = r["fraction_times_s"]
    done = r["completion_time_s"]
    return {
        "config": config,
        "distribution": dist,
        "algorithm": alg,
        "seed": seed,
        "completion_time_s": done if done is not None else sc.time_limit_s,
        "censored": r["censored"],
        "t80_s": ft[7],
        "t90_s": ft[8],
        "t100_s": ft[9],
        "collected": r["collected"],
        "wall_s": round(r["wall_s"], 3),
    }


def load(path):
    if not os.path.exists(path):
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/paper_effect.csv")
    ap.add_argument("--configs", default="faithful,switches")
    ap.add_argument("--distributions", default="random,clustered,powerlaw")
    args = ap.parse_args()
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    configs = args.configs.split(",")
    dists = args.distributions.split(",")
    done = {(r["config"], r["distribution"], r["algorithm"], int(r["seed"])) for r in load(args.out)}
    jobs = [
        (c, d, a, s)
        for c in configs
        for d in dists
        for s in range(args.seeds)
        for a in ("cpfa", "gcfa")
        if (c, d, a, s) not in done
    ]
    t0 = time.time()
    new = not os.path.exists(args.out)
    with open(args.out, "a", newline="") as f, mp.Pool(args.workers) as pool:
        w = csv.DictWriter(f, FIELDS)
        if new:
            w.writeheader()
        for k, row in enumerate(pool.imap_unordered(one, jobs), 1):
            w.writerow(row)
            f.flush()
            if k % 20 == 0:
                print(f"  {k}/{len(jobs)} trials, {time.time() - t0:.0f} s", file=sys.stderr)
    report(load(args.out), configs, dists, args.seeds)
    return 0


def _f(v):
    return None if v in ("", None) else float(v)


def report(rows, configs, dists, seeds) -> None:
    rng = np.random.default_rng(12345)  # the bootstrap's own stream, fixed for a stable print
    print(
        f"{'config':10} {'dist':9} {'CPFA med [95% CI]':>26} {'GCFA med [95% CI]':>26} "
        f"{'GCFA/CPFA [95% CI]':>22} {'90-100% CPFA':>12} {'GCFA':>7} {'p (MWU)':>9} "
        f"{'A12':>5} {'cens':>5}"
    )
    out = []
    for c in configs:
        for d in dists:
            by = {
                a: {
                    int(r["seed"]): r
                    for r in rows
                    if r["config"] == c and r["distribution"] == d and r["algorithm"] == a
                }
                for a in ("cpfa", "gcfa")
            }
            common = sorted(set(by["cpfa"]) & set(by["gcfa"]))[:seeds]
            if not common:
                continue
            t = {a: np.array([float(by[a][s]["completion_time_s"]) for s in common]) for a in by}
            last = {
                a: np.array(
                    [
                        _f(by[a][s]["t100_s"]) - _f(by[a][s]["t90_s"])
                        for s in common
                        if _f(by[a][s]["t100_s"]) is not None
                    ]
                )
                for a in by
            }
            cens = {a: sum(by[a][s]["censored"] == "True" for s in common) for a in by}
            ci = {a: stats.bootstrap_median_ci(t[a], rng) for a in t}
            ratio, lo, hi = stats.paired_ratio_ci(t["gcfa"], t["cpfa"], rng)
            p = stats.mann_whitney_p(t["gcfa"], t["cpfa"])
            a12 = stats.vargha_delaney_a12(t["gcfa"], t["cpfa"])
            print(
                f"{c:10} {d:9} {np.median(t['cpfa']):7.0f} [{ci['cpfa'][0]:5.0f}-{ci['cpfa'][1]:5.0f}]"
                f"{'':5} {np.median(t['gcfa']):7.0f} [{ci['gcfa'][0]:5.0f}-{ci['gcfa'][1]:5.0f}]"
                f"{'':5} {ratio:6.3f} [{lo:.3f}-{hi:.3f}] {np.median(last['cpfa']):12.0f}"
                f" {np.median(last['gcfa']):7.0f} {p:9.2g} {a12:5.2f} "
                f"{cens['cpfa']}/{cens['gcfa']}  (n={len(common)})"
            )
            out.append(
                {
                    "config": c,
                    "distribution": d,
                    "n": len(common),
                    "ratio": ratio,
                    "ratio_ci": [lo, hi],
                    "p": p,
                    "a12": a12,
                }
            )
    print(json.dumps(out))


if __name__ == "__main__":
    sys.exit(main())
