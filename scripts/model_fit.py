"""How close our world comes to ARGoS's completion times, setup by setup: CPFA and GCFA
on Experiment II's layouts (16 robots, 14 m, 48 resources, the paper's set) in the
harness setup, without its walls and as CPFA-ARGoS ships, in our world under the argos
profile as it is and with the model of the edge (search.edge_target = "held",
docs/model.md), each paired with ARGoS's runs on the same layouts.

    python scripts/model_fit.py > docs/results/model_fit.md

Each cell is the ratio of medians, ours over ARGoS, with a paired bootstrap 95 % CI over
the layouts (a censored run counts at its time limit, as in `forage report`). A row fits
when the ratio lies within 10 % of 1 and its interval spans 1.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from experiments.report import load  # noqa: E402
from experiments.stats import paired_ratio_ci  # noqa: E402

RESULTS = Path(__file__).resolve().parent.parent / "experiments" / "fidelity" / "results"
SETUPS = (  # (setup, ARGoS's runs, ours under the profile, ours under the model)
    ("harness", "exp2_argos", "exp2_profile", "exp2_model"),
    ("no walls", "exp2_argos_nowalls", "exp2_profile_nowalls", "exp2_model_nowalls"),
    ("as shipped", "exp2_argos_shipped", "exp2_shipped_profile", "exp2_shipped_model"),
)
DISTRIBUTIONS = ("random", "powerlaw", "clustered")
ALGORITHMS = ("cpfa", "gcfa")
TOLERANCE = 0.10
SEED = 20261225  # the bootstrap's generator


def times(name: str) -> dict[tuple[str, str], pd.Series]:
    """Completion times (s) by (distribution, algorithm), indexed by seed index."""
    frame = load(RESULTS / f"{name}.parquet")
    frame = frame[frame["algorithm"].isin(ALGORITHMS)]
    return {
        key: group.set_index("seed_index")["completion"].sort_index()
        for key, group in frame.groupby(["distribution", "algorithm"])
    }


def fits(r: float, lo: float, hi: float) -> bool:
    return abs(r - 1) <= TOLERANCE and lo <= 1 <= hi


def cell(ours: pd.Series, argos: pd.Series, rng) -> tuple[str, bool]:
    both = ours.index.intersection(argos.index)
    r, lo, hi = paired_ratio_ci(ours[both], argos[both], rng)
    return f"{np.median(ours[both]):,.0f}, {r:.2f} [{lo:.2f}–{hi:.2f}]", fits(r, lo, hi)


def table() -> str:
    rng = np.random.default_rng(SEED)
    lines = [
        "| setup | distribution | algorithm | layouts | ARGoS (s) | argos profile: ours (s), ours / ARGoS [95 % CI] "
        "| fits | with the edge held: ours (s), ours / ARGoS [95 % CI] | fits |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for setup, *names in SETUPS:
        argos, profile, model = (times(n) for n in names)
        for d in DISTRIBUTIONS:
            for a in ALGORITHMS:
                ref = argos[(d, a)]
                ref = ref[ref.index.intersection(model[(d, a)].index)]
                n = len(ref.index.intersection(model[(d, a)].index))
                before, ok_before = cell(profile[(d, a)], ref, rng)
                after, ok_after = cell(model[(d, a)], ref, rng)
                lines.append(
                    f"| {setup} | {d} | {a.upper()} | {n} | {np.median(ref):,.0f} | {before} | "
                    f"{'yes' if ok_before else 'no'} | {after} | {'yes' if ok_after else 'no'} |"
                )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.stdout.write(table())
