"""The GCFA+ ablation as one table: each variant's median per distribution, its ratio to
CPFA, and the step that matters for an ablation — "+m" against the variant before it,
"-m" against "all" — as a paired ratio with a bootstrap 95 % CI, Wilcoxon signed-rank p
(Holm-corrected over the table) and Â12.

    python scripts/ablation_table.py results/gcfa_plus/ablation.parquet [--plot OUT.png]

Only seeds run for every variant of a distribution are used (a sweep stopped part way
holds complete paired sets, seed by seed).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
from scipy.stats import wilcoxon

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from experiments import stats  # noqa: E402
from experiments.report import BOOT_SEED, load  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("parquet")
    ap.add_argument("--plot", help="also draw one box plot per distribution into this PNG")
    args = ap.parse_args()
    frame = load(args.parquet)
    print(table(frame), end="")
    if args.plot:
        plot(frame, variants(frame), sorted(frame["axis.distribution"].unique()), args.plot)
    return 0


def variants(frame) -> list[str]:
    """The variants in the sweep's order."""
    return frame.groupby("algorithm")["variant_rank"].min().sort_values().index.tolist()


def table(frame) -> str:
    """The step table of a loaded ablation sweep (``experiments.report.load``), as Markdown."""
    order = variants(frame)
    dists = sorted(frame["axis.distribution"].unique())
    rng = np.random.default_rng(BOOT_SEED)
    cells, tests = {}, []
    for d in dists:
        sub = frame[frame["axis.distribution"] == d]
        seeds = paired_seeds(sub, order)
        t = {v: sub[sub["algorithm"] == v].set_index("seed").loc[seeds, "completion"] for v in order}
        for k, v in enumerate(order):
            x = t[v].to_numpy()
            ratio, lo, hi = stats.paired_ratio_ci(x, t["cpfa"].to_numpy(), rng)
            ref = "all" if v.startswith("-") else order[k - 1] if v.startswith("+") or v == "all" else None
            step = None
            if ref is not None and ref in t and v not in ("cpfa", "gcfa"):
                y = t[ref].to_numpy()
                s, slo, shi = stats.paired_ratio_ci(x, y, rng)
                p = float(wilcoxon(x, y).pvalue) if np.any(x != y) else 1.0
                step = [ref, s, slo, shi, p, stats.vargha_delaney_a12(x, y)]
                tests.append(step)
            cells[(v, d)] = (float(np.median(x)), ratio, lo, hi, step, len(seeds))
    holm = stats.holm([s[4] for s in tests])
    for s, h in zip(tests, holm):
        s.append(h)
    n = {d: cells[("cpfa", d)][5] for d in dists}
    lines = ["| variant | " + " | ".join(f"{d} (n={n[d]}): median, / CPFA, step [95 % CI] p Â12" for d in dists) + " |"]
    lines.append("|---|" + "---|" * len(dists))
    for v in order:
        row = []
        for d in dists:
            med, ratio, lo, hi, step, _ = cells[(v, d)]
            text = f"{med:.0f}, {ratio:.2f}"
            if step is not None:
                ref, s, slo, shi, _p, a12, ph = step
                text += f", vs {ref}: {s:.2f} [{slo:.2f}–{shi:.2f}] p={ph:.2g} Â12={a12:.2f}"
            row.append(text)
        lines.append(f"| {v} | " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def paired_seeds(sub, order):
    """The seeds of one distribution's runs that every variant ran."""
    complete = sub.groupby("seed")["algorithm"].nunique()
    return complete[complete == len(order)].index


def plot(frame, order, dists, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(dists), 1, figsize=(12, 3.2 * len(dists)), sharex=True)
    for ax, d in zip(np.atleast_1d(axes), dists):
        sub = frame[frame["axis.distribution"] == d]
        sub = sub[sub["seed"].isin(paired_seeds(sub, order))]
        data = [sub[sub["algorithm"] == v]["completion"].to_numpy() for v in order]
        ax.boxplot(data, widths=0.6)
        ax.axhline(np.median(data[0]), color="#d62728", ls="--", lw=1, label="CPFA median")
        ax.set_ylabel("completion (s)")
        ax.set_title(f"{d}: GCFA+ ablation (each variant on the same layouts)", fontsize=10)
        ax.legend(loc="upper right", fontsize=8)
    ax.set_xticks(range(1, len(order) + 1), order, rotation=60, ha="right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
