"""A sweep whose resources come back (``world.respawn``): its trials run their time and
are measured as rates, reported with the statistics completion times get.

Per configuration and algorithm: the median, IQR and mean deliveries a minute, and a
minute per robot; against the baseline (CPFA), on common seeds: the ratio of medians
with a paired bootstrap CI (above 1: more deliveries than CPFA), Mann-Whitney U p
(Holm-corrected across configurations) and Vargha-Delaney A12 (above 0.5: more).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from rich.table import Table

from experiments import stats

RATE, PER_ROBOT = "deliveries_per_min", "deliveries_per_min_per_robot"
COLUMNS = ("algorithm", "n", "median", "q1", "q3", "mean", "per_robot", "ratio", "ratio_lo", "ratio_hi")
COLUMNS += ("p", "p_holm", "a12", "pairs")


def is_rate_sweep(frame: pd.DataFrame) -> bool:
    """Every trial measured as a rate (the resources came back)."""
    return RATE in frame and bool(frame[RATE].notna().all())


def summarise(frame: pd.DataFrame, configs: list[str], order: list[str], baseline: str, seed: int) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    groups = frame.groupby(configs, dropna=False, sort=True) if configs else [((), frame)]
    out = []
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        conf = {c.removeprefix("axis."): v for c, v in zip(configs, key)}
        base = g[g["algorithm"] == baseline].set_index("seed")
        for alg in [a for a in order if a in set(g["algorithm"])]:
            a = g[g["algorithm"] == alg].set_index("seed")
            r = a[RATE].to_numpy(dtype=float)
            row = {
                **conf,
                "algorithm": alg,
                "n": len(a),
                "median": float(np.median(r)),
                "q1": float(np.quantile(r, 0.25)),
                "q3": float(np.quantile(r, 0.75)),
                "mean": float(np.mean(r)),
                "per_robot": float(np.median(a[PER_ROBOT].to_numpy(dtype=float))),
            }
            common = a.index.intersection(base.index)
            if alg != baseline and len(common):
                x, y = a.loc[common, RATE].to_numpy(float), base.loc[common, RATE].to_numpy(float)
                ratio, lo, hi = stats.paired_ratio_ci(x, y, rng)
                row.update(ratio=ratio, ratio_lo=lo, ratio_hi=hi, p=stats.mann_whitney_p(x, y))
                row.update(a12=stats.vargha_delaney_a12(x, y), pairs=len(common))
            out.append(row)
    table = pd.DataFrame(out)
    if "p" in table:
        mask = table["p"].notna()
        table.loc[mask, "p_holm"] = stats.holm(table.loc[mask, "p"].tolist())
    return table


def _compared(r) -> bool:
    return isinstance(r.get("ratio"), float) and not math.isnan(r["ratio"])


def markdown(table: pd.DataFrame, title: str) -> str:
    conf = [c for c in table.columns if c not in COLUMNS]
    head = conf + ["algorithm", "n", "deliveries/min", "IQR", "mean", "per robot", "ratio [95% CI]", "p (Holm)", "A12"]
    lines = [
        f"# {title}",
        "",
        "Deliveries a minute of simulated time over each trial's fixed length (its resources "
        "come back: world.respawn); per robot: the median of deliveries a minute a robot. "
        "Ratio = median(algorithm) / median(CPFA) with a paired bootstrap 95 % CI (above 1: "
        "more deliveries); p = Mann-Whitney U, Holm-corrected across configurations; "
        "A12 > 0.5 means more deliveries than CPFA.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for _, r in table.iterrows():
        cells = [str(r[c]) for c in conf] + [r["algorithm"], str(r["n"]), f"{r['median']:.2f}"]
        cells += [f"{r['q1']:.2f}-{r['q3']:.2f}", f"{r['mean']:.2f}", f"{r['per_robot']:.3f}"]
        if _compared(r):
            cells += [f"{r['ratio']:.2f} [{r['ratio_lo']:.2f}-{r['ratio_hi']:.2f}]", f"{r['p_holm']:.2g}"]
            cells += [f"{r['a12']:.2f}"]
        else:
            cells += ["", "", ""]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def rich_table(table: pd.DataFrame, title: str) -> Table:
    conf = [c for c in table.columns if c not in COLUMNS]
    t = Table(title=title)
    for c in conf + ["alg", "n", "deliveries/min", "IQR", "per robot", "ratio [CI]", "p Holm", "A12"]:
        t.add_column(c, justify="right")
    for _, r in table.iterrows():
        has = _compared(r)
        t.add_row(
            *[str(r[c]) for c in conf],
            r["algorithm"],
            str(r["n"]),
            f"{r['median']:.2f}",
            f"{r['q1']:.2f}-{r['q3']:.2f}",
            f"{r['per_robot']:.3f}",
            f"{r['ratio']:.2f} [{r['ratio_lo']:.2f}-{r['ratio_hi']:.2f}]" if has else "",
            f"{r['p_holm']:.2g}" if has else "",
            f"{r['a12']:.2f}" if has else "",
        )
    return t
