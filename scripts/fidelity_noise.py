"""Our world against itself on the same layouts: what the fidelity target asks of two runs
of one simulator.

The first file's runs stand where ARGoS's stand in `forage report` (the reference), the
second's are a replicate of the same layouts (``world.replicate`` > 0: the same layout,
every other random draw afresh). The very comparison of experiments/fidelity.py then
gives the ratio, its paired CI and the 50/80/90 % ratios that a simulator identical to
the reference meets with this many layouts. (The second file may hold other runs of the
same layouts too, a variant each: each is compared with the first file's.) With ``--pairs``, the share of draws of that
many layouts (resampled from these pairs, each pair's two runs swapped at random) in
which the identical simulator meets the whole target: an estimate of how many layouts the
target needs.

    python scripts/fidelity_noise.py experiments/fidelity/results/profile.parquet \\
        experiments/fidelity/results/profile_replicate.parquet --pairs 50 100 200
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
import pandas as pd

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from experiments import fidelity, stats  # noqa: E402

DRAW_SEED = 20261220  # the resampling's own generator: the estimate is reproducible


def against_itself(reference: pd.DataFrame, replicate: pd.DataFrame) -> pd.DataFrame:
    reference = reference[reference["seed"].isin(replicate["seed"])].copy()
    reference["harness"] = fidelity.ARGOS  # the reference's place in the comparison
    both = pd.concat([reference, replicate], ignore_index=True).drop(columns="seed_index")  # one half: all
    return fidelity.compare(both).drop(columns=["half", "speed_ours", "speed_argos"])


def pairs_of(reference: pd.DataFrame, replicate: pd.DataFrame, distribution: str):
    """(reference, replicate) completion and share times, one row a layout."""
    keep = ["seed", "completion_time_s", "fraction_times_s"]
    a = reference[reference["distribution"] == distribution][keep]
    b = replicate[replicate["distribution"] == distribution][keep]
    both = a.merge(b, on="seed", suffixes=("_ref", "_rep"))
    shares = list(fidelity.FRACTIONS.values())
    frac = [np.array([list(t) for t in both[f"fraction_times_s_{side}"]], float)[:, shares] for side in ("ref", "rep")]
    return both["completion_time_s_ref"].to_numpy(float), both["completion_time_s_rep"].to_numpy(float), *frac


def share_meeting(ref, rep, fref, frep, n: int, draws: int, rng) -> float:
    """How often n layouts drawn from these pairs meet the target, identical simulators."""
    met = 0
    for _ in range(draws):
        i = rng.integers(0, len(ref), n)
        # each pair's two runs swapped at random: the two sides are exchangeable, as two
        # runs of one simulator are, so the draws' true ratio is 1 and not this sample's
        swap = rng.random(n) < 0.5
        a, b = np.where(swap, ref[i], rep[i]), np.where(swap, rep[i], ref[i])
        fa, fb = np.where(swap[:, None], fref[i], frep[i]), np.where(swap[:, None], frep[i], fref[i])
        ratio, lo, hi = stats.paired_ratio_ci(a, b, rng, n_boot=2000)
        row = {"ratio": ratio, "ratio_lo": lo, "ratio_hi": hi}
        for k, name in enumerate(fidelity.FRACTIONS):
            row[f"ratio_{name}"] = float(np.median(fa[:, k]) / np.median(fb[:, k]))
        met += fidelity.meets_target(row)
    return met / draws


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("reference")
    ap.add_argument("replicate")
    ap.add_argument("--pairs", type=int, nargs="*", default=[], help="layout counts to estimate the target at")
    ap.add_argument("--draws", type=int, default=200)
    args = ap.parse_args(argv)
    reference, replicate = pd.read_parquet(args.reference), pd.read_parquet(args.replicate)
    table = against_itself(reference, replicate)
    print("Second file's runs / first file's on the same layouts (ratio of medians, paired bootstrap 95 % CI)\n")
    print("| distribution | world | pairs | ratio [95 % CI] | CI width | 50 % | 80 % | 90 % | target |")
    print("|---|---|---|---|---|---|---|---|---|")
    for _, r in table.iterrows():
        print(
            f"| {r['distribution']} | {r['world']} | {r['pairs']} "
            f"| {r['ratio']:.2f} [{r['ratio_lo']:.2f}-{r['ratio_hi']:.2f}] "
            f"| {r['ratio_hi'] - r['ratio_lo']:.2f} | {r['ratio_50']:.2f} | {r['ratio_80']:.2f} "
            f"| {r['ratio_90']:.2f} | {'met' if r['meets_target'] else 'not met'} |"
        )
    if args.pairs:
        rng = np.random.default_rng(DRAW_SEED)
        print(f"\nShare of {args.draws} draws of n layouts in which identical simulators meet the target\n")
        print("| distribution | " + " | ".join(f"n = {n}" for n in args.pairs) + " |")
        print("|---|" + "---|" * len(args.pairs))
        for dist in table["distribution"].unique():
            data = pairs_of(reference, replicate, dist)
            shares = [share_meeting(*data, n, args.draws, rng) for n in args.pairs]
            print(f"| {dist} | " + " | ".join(f"{x:.0%}" for x in shares) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
