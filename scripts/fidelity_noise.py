"""Our world against itself on the same layouts: what the fidelity target asks of two runs
of one simulator.

The first file's runs stand where ARGoS's stand in `forage report` (the reference), the
second's are a replicate of the same layouts (``world.replicate`` > 0: the same layout,
every other random draw afresh). The very comparison of experiments/fidelity.py then
gives the ratio, its paired CI and the 50/80/90 % ratios that a simulator identical to
the reference meets with this many layouts.

    python scripts/fidelity_noise.py experiments/fidelity/results/profile.parquet \\
        experiments/fidelity/results/profile_replicate.parquet
"""

from __future__ import annotations

import argparse
import os
import sys

import pandas as pd

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from experiments import fidelity  # noqa: E402


def against_itself(reference: pd.DataFrame, replicate: pd.DataFrame) -> pd.DataFrame:
    reference = reference[reference["seed"].isin(replicate["seed"])].copy()
    reference["harness"] = fidelity.ARGOS  # the reference's place in the comparison
    both = pd.concat([reference, replicate], ignore_index=True).drop(columns="seed_index")  # one half: all
    return fidelity.compare(both).drop(columns=["half", "speed_ours", "speed_argos"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("reference")
    ap.add_argument("replicate")
    args = ap.parse_args(argv)
    table = against_itself(pd.read_parquet(args.reference), pd.read_parquet(args.replicate))
    print("Replicate / reference on the same layouts (ratio of medians, paired bootstrap 95 % CI)\n")
    print("| distribution | pairs | ratio [95 % CI] | CI width | 50 % | 80 % | 90 % | target |")
    print("|---|---|---|---|---|---|---|---|")
    for _, r in table.iterrows():
        print(
            f"| {r['distribution']} | {r['pairs']} | {r['ratio']:.2f} [{r['ratio_lo']:.2f}-{r['ratio_hi']:.2f}] "
            f"| {r['ratio_hi'] - r['ratio_lo']:.2f} | {r['ratio_50']:.2f} | {r['ratio_80']:.2f} "
            f"| {r['ratio_90']:.2f} | {'met' if r['meets_target'] else 'not met'} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
