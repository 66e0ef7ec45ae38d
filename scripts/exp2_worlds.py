"""The paper's Experiment II in every world we run it in, as one table: GCFA against CPFA
(16 robots, 14 m, 48 resources, the paper's parameter set) in ARGoS in the harness's
setup, in that setup without its walls and as CPFA-ARGoS ships, in our default world,
and in our world under the argos profile (with and without walls) and the argos_shipped
profile, each as it is and with the model of the edge (search.edge_target = "held"),
beside the paper's own figures.

    python scripts/exp2_worlds.py > docs/results/exp2_worlds.md

Each world's row is `forage report`'s comparison of its committed runs (experiments/report.py:
the ratio of medians with a paired bootstrap 95 % CI, Mann-Whitney p Holm-corrected over
the world's three distributions, A12 < 0.5 when GCFA is faster), on the seeds both
algorithms ran; the 10 % intervals are medians over the runs.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from experiments.report import common_seeds, load, summarise  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "experiments" / "fidelity" / "results"
WORLDS = (  # (label, committed runs)
    ("ARGoS, harness setup", RESULTS / "exp2_argos.parquet"),
    ("ARGoS, harness setup without walls", RESULTS / "exp2_argos_nowalls.parquet"),
    ("ARGoS as shipped", RESULTS / "exp2_argos_shipped.parquet"),
    ("ours, default world", ROOT / "experiments" / "paper" / "results" / "exp2_tenths.parquet"),
    ("ours, argos profile", RESULTS / "exp2_profile.parquet"),
    ("ours, argos profile without walls", RESULTS / "exp2_profile_nowalls.parquet"),
    ("ours, argos_shipped profile", RESULTS / "exp2_shipped_profile.parquet"),
    ("ours, argos profile, edge held", RESULTS / "exp2_model.parquet"),
    ("ours, argos profile without walls, edge held", RESULTS / "exp2_model_nowalls.parquet"),
    ("ours, argos_shipped profile, edge held", RESULTS / "exp2_shipped_model.parquet"),
)
# The paper's Experiment II (ARGoS): overall "-33 %" (random), "-14 %" (power-law) and no
# difference (clustered) in its text; the intervals from its Table "Time of the Final
# Collection Phases" (CPFA 80->90, GCFA 80->90, CPFA 90->100, GCFA 90->100, s).
PAPER = {
    "random": ("0.67", (562.5, 298.6, 1755.2, 900.8)),
    "powerlaw": ("0.86", (395.5, 313.7, 1199.2, 774.8)),
    "clustered": ("no difference", (401.4, 394.0, 593.5, 680.7)),
}
DISTRIBUTIONS = ("random", "powerlaw", "clustered")


def world_rows(label: str, path: Path) -> dict[str, str]:
    """One world's row text per distribution, from its committed runs."""
    frame = load(path)
    frame = frame[frame["algorithm"].isin(["cpfa", "gcfa"])]
    frame, _ = common_seeds(frame)
    table = summarise(frame).set_index(["distribution", "algorithm"])
    rows = {}
    for d in DISTRIBUTIONS:
        c, g = table.loc[(d, "cpfa")], table.loc[(d, "gcfa")]
        rows[d] = (
            f"| {d} | {label} | {int(g['pairs'])} | {c['median_s']:,.0f} | {g['median_s']:,.0f} | "
            f"{g['ratio']:.2f} [{g['ratio_lo']:.2f}–{g['ratio_hi']:.2f}] | {g['p_holm']:.2g} | {g['a12']:.2f} | "
            f"{c['i80_90_s']:,.0f} / {g['i80_90_s']:,.0f} | {c['i90_100_s']:,.0f} / {g['i90_100_s']:,.0f} |"
        )
    return rows


def table() -> str:
    lines = [
        "| distribution | world | pairs | CPFA median (s) | GCFA median (s) | GCFA / CPFA [95 % CI] "
        "| p (Holm) | A12 | 80→90 % CPFA / GCFA (s) | 90→100 % CPFA / GCFA (s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    worlds = [world_rows(label, path) for label, path in WORLDS]
    for d in DISTRIBUTIONS:
        ratio, (c8, g8, c9, g9) = PAPER[d]
        paper = f"| {d} | the paper (ARGoS) | 30 | – | – | {ratio} | – | – |"
        lines.append(f"{paper} {c8:,.1f} / {g8:,.1f} | {c9:,.1f} / {g9:,.1f} |")
        lines.extend(rows[d] for rows in worlds)
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.stdout.write(table())
