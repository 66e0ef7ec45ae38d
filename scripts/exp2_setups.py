"""What each part of the setup costs CPFA and GCFA, in ARGoS and in our world under its
profiles: Experiment II (16 robots, 14 m, 48 resources, the paper's parameter set) in the
harness's setup, in that setup without its walls, and as CPFA-ARGoS ships; ours also with
the model of the edge (search.edge_target = "held").

    python scripts/exp2_setups.py > docs/results/exp2_setups.md

The harness's setup and its wall-less variant run on the same layouts (seed index i is
the same layout in exp2_argos.toml and exp2_argos_nowalls.toml), so the walls' cost is a paired ratio of medians with a
paired bootstrap 95 % CI. The shipped setup places its own resources, so what is left
(CPFA-ARGoS's placement and its 0.2 m start grid together) is a ratio of medians of
different layouts, its CI from resampling each batch on its own.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from experiments.report import load  # noqa: E402
from experiments.stats import paired_ratio_ci, ratio_ci  # noqa: E402

RESULTS = Path(__file__).resolve().parent.parent / "experiments" / "fidelity" / "results"
WORLDS = (  # (label, harness setup, without walls, as shipped)
    ("ARGoS", "exp2_argos", "exp2_argos_nowalls", "exp2_argos_shipped"),
    ("ours", "exp2_profile", "exp2_profile_nowalls", "exp2_shipped_profile"),
    ("ours, edge held", "exp2_model", "exp2_model_nowalls", "exp2_shipped_model"),
)
DISTRIBUTIONS = ("random", "powerlaw", "clustered")
ALGORITHMS = ("cpfa", "gcfa")
SEED = 20261221  # the bootstrap's generator


def times(path: Path) -> dict[tuple[str, str], pd.Series]:
    """Completion times (s) by (distribution, algorithm), indexed by seed index (a censored
    run counts at its time limit, as in `forage report`)."""
    frame = load(path)
    frame = frame[frame["algorithm"].isin(ALGORITHMS)]
    return {
        key: group.set_index("seed_index")["completion"].sort_index()
        for key, group in frame.groupby(["distribution", "algorithm"])
    }


def row(world: str, key: tuple[str, str], harness, nowalls, shipped, rng: np.random.Generator) -> str:
    d, a = key
    paired = harness.index.intersection(nowalls.index)
    walls, w_lo, w_hi = paired_ratio_ci(harness[paired], nowalls[paired], rng)
    rest, r_lo, r_hi = ratio_ci(nowalls[paired], shipped, rng)
    return (
        f"| {d} | {a.upper()} | {world} | {len(paired)} | {np.median(harness[paired]):,.0f} | "
        f"{np.median(nowalls[paired]):,.0f} | {len(shipped)} | {np.median(shipped):,.0f} | "
        f"{walls:.2f} [{w_lo:.2f}–{w_hi:.2f}] | {rest:.2f} [{r_lo:.2f}–{r_hi:.2f}] |"
    )


def table() -> str:
    rng = np.random.default_rng(SEED)
    batches = {label: [times(RESULTS / f"{name}.parquet") for name in names] for label, *names in WORLDS}
    lines = [
        "| distribution | algorithm | world | layouts | harness setup (s) | without walls (s) "
        "| shipped layouts | as shipped (s) | walls: harness / without [95 % CI] "
        "| placement and grid: without walls / shipped [95 % CI] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for d in DISTRIBUTIONS:
        for a in ALGORITHMS:
            for label, _, _, _ in WORLDS:
                harness, nowalls, shipped = (b[(d, a)] for b in batches[label])
                lines.append(row(label, (d, a), harness, nowalls, shipped, rng))
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.stdout.write(table())
