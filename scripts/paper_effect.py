"""Does the paper's GCFA effect appear in our physics? Paired seeds, both algorithms.

For each distribution on the default scenario (14 m, 16 robots, 48 resources) and
each configuration (the faithful defaults; the three mechanism switches in CONFIGS
below flipped), run CPFA and GCFA on the same seeds and print: median
completion time with a bootstrap CI, the GCFA/CPFA ratio of medians with a
paired bootstrap CI, the median 90->100 % interval, Mann-Whitney p, A12.

    python scripts/paper_effect.py --seeds 100 --workers 2 --out results/paper_effect.csv
    python scripts/paper_effect.py --out results/paper_effect.csv --markdown   # docs/results.md's table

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
    "git_commit",
    "git_dirty",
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
        "git_commit": r["git_commit"],
        "git_dirty": r["git_dirty"],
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
    ap.add_argument("--markdown", action="store_true", help="print the table for docs/results.md instead, run nothing")
    args = ap.parse_args()
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    configs = args.configs.split(",")
    dists = args.distributions.split(",")
    if args.markdown:
        print(markdown(load(args.out), configs, dists, args.seeds), end="")
        return 0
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


# The paper's Experiment II (48 resources): GCFA / CPFA of the completion time (its text:
# -33 % random, -14 % power-law, "no difference" clustered) and of the 90 -> 100 % interval
# (its Table "late game": 900.8 / 1755.2, 774.8 / 1199.2, 680.7 / 593.5)
PAPER = {"random": (0.67, 900.8 / 1755.2), "powerlaw": (0.86, 774.8 / 1199.2), "clustered": (None, 680.7 / 593.5)}


def summarise(rows, configs, dists, seeds) -> list[dict]:
    """Per configuration and distribution: the paired figures of GCFA against CPFA."""
    rng = np.random.default_rng(12345)  # the bootstrap's own stream, fixed for a stable print
    out = []
    for c in configs:
        for d in dists:
            by = {
                a: {int(r["seed"]): r for r in rows if (r["config"], r["distribution"], r["algorithm"]) == (c, d, a)}
                for a in ("cpfa", "gcfa")
            }
            common = sorted(set(by["cpfa"]) & set(by["gcfa"]))[:seeds]
            if not common:
                continue
            t = {a: np.array([float(by[a][s]["completion_time_s"]) for s in common]) for a in by}
            last = {
                a: np.array([_f(by[a][s]["t100_s"]) - _f(by[a][s]["t90_s"]) for s in common if by[a][s]["t100_s"]])
                for a in by
            }
            ci = {a: stats.bootstrap_median_ci(t[a], rng) for a in t}
            ratio, lo, hi = stats.paired_ratio_ci(t["gcfa"], t["cpfa"], rng)
            out.append(
                {
                    "config": c,
                    "distribution": d,
                    "n": len(common),
                    "median": {a: float(np.median(t[a])) for a in t},
                    "median_ci": ci,
                    "ratio": ratio,
                    "ratio_ci": [lo, hi],
                    "last": {a: float(np.median(last[a])) for a in last},
                    "p": stats.mann_whitney_p(t["gcfa"], t["cpfa"]),
                    "a12": stats.vargha_delaney_a12(t["gcfa"], t["cpfa"]),
                    "censored": {a: sum(by[a][s]["censored"] == "True" for s in common) for a in by},
                }
            )
    return out


def report(rows, configs, dists, seeds) -> None:
    print(
        f"{'config':10} {'dist':9} {'CPFA med [95% CI]':>26} {'GCFA med [95% CI]':>26} "
        f"{'GCFA/CPFA [95% CI]':>22} {'90-100% CPFA':>12} {'GCFA':>7} {'p (MWU)':>9} "
        f"{'A12':>5} {'cens':>5}"
    )
    out = summarise(rows, configs, dists, seeds)
    for r in out:
        m, ci, (lo, hi), last, cens = r["median"], r["median_ci"], r["ratio_ci"], r["last"], r["censored"]
        print(
            f"{r['config']:10} {r['distribution']:9} {m['cpfa']:7.0f} [{ci['cpfa'][0]:5.0f}-{ci['cpfa'][1]:5.0f}]"
            f"{'':5} {m['gcfa']:7.0f} [{ci['gcfa'][0]:5.0f}-{ci['gcfa'][1]:5.0f}]"
            f"{'':5} {r['ratio']:6.3f} [{lo:.3f}-{hi:.3f}] {last['cpfa']:12.0f}"
            f" {last['gcfa']:7.0f} {r['p']:9.2g} {r['a12']:5.2f} "
            f"{cens['cpfa']}/{cens['gcfa']}  (n={r['n']})"
        )
    keep = ("config", "distribution", "n", "ratio", "ratio_ci", "p", "a12")
    print(json.dumps([{k: r[k] for k in keep} for r in out]))


def markdown(rows, configs, dists, seeds) -> str:
    """The table docs/results.md shows, the paper's figures beside ours."""
    head = (
        "| config | distribution | n | CPFA median [95 % CI] | GCFA median [95 % CI] | GCFA / CPFA [95 % CI] "
        "| paper | 90→100 % CPFA | 90→100 % GCFA | GCFA / CPFA | paper | p (MWU) | A12 |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    )
    lines = [head]
    for r in summarise(rows, configs, dists, seeds):
        m, ci, (lo, hi), last = r["median"], r["median_ci"], r["ratio_ci"], r["last"]
        overall, tail = PAPER[r["distribution"]]
        lines.append(
            f"| {r['config']} | {r['distribution']} | {r['n']} "
            f"| {m['cpfa']:.0f} [{ci['cpfa'][0]:.0f}–{ci['cpfa'][1]:.0f}] "
            f"| {m['gcfa']:.0f} [{ci['gcfa'][0]:.0f}–{ci['gcfa'][1]:.0f}] "
            f"| {r['ratio']:.3f} [{lo:.3f}–{hi:.3f}] | {'≈ 1' if overall is None else f'{overall:.2f}'} "
            f"| {last['cpfa']:.0f} | {last['gcfa']:.0f} | {last['gcfa'] / last['cpfa']:.2f} | {tail:.2f} "
            f"| {r['p']:.2g} | {r['a12']:.2f} |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
