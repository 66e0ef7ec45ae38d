"""Our world against ARGoS on the same layouts: the simulator comparison of `forage report`.

Rows from scripts/argos/run.py (``harness == "argos"``) are the reference; every other row
is a run in our world, named by its world profile (``world.profile``, "default" when
unset) and its sweep variant if it has one. A run of ours pairs with the ARGoS run of the
same scenario fields and seed, which is the same layout. Per distribution, world and half
(seed indices below half the sweep's seed count calibrate, the rest are held out): the
ratio of our median completion time to ARGoS's with a paired bootstrap 95 % CI,
Mann-Whitney p, A12 (below 0.5: ours faster), the same ratio at 50 %, 80 % and 90 %
collected, and each simulator's speed.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd

from experiments import stats

ARGOS = "argos"
BOOT_SEED = 20261219  # the bootstrap's own generator: a report is reproducible
PAIR_KEY = ["ran", "distribution", "robots", "arena_m", "resources", "seed"]  # ran: the algorithm
# the one layout set split into a calibration and a held-out half (the argos profile was
# checked on CPFA there); every other comparison is a check of all its layouts
CALIBRATION_SWEEP = "cpfa_argos"
FRACTIONS = {"50": 4, "80": 7, "90": 8}  # share collected -> index into fraction_times_s
# The target for a calibrated profile on the held-out half.
RATIO_WITHIN = (0.9, 1.1)
CI_WITHIN = (0.85, 1.15)
FRACTION_WITHIN = 0.15


def has_argos(frame: pd.DataFrame) -> bool:
    return "harness" in frame and bool((frame["harness"] == ARGOS).any())


def only_argos(frame: pd.DataFrame) -> bool:
    return "harness" in frame and bool((frame["harness"] == ARGOS).all())


def world_of(overrides) -> str:
    """A row's world profile, from its overrides (a map, or a sweep row's JSON text)."""
    if isinstance(overrides, str):
        overrides = json.loads(overrides) if overrides else {}
    if not isinstance(overrides, dict):
        return "default"
    return str(overrides.get("world.profile", "default"))


def _prepare(frame: pd.DataFrame) -> pd.DataFrame:
    frame = frame.copy()
    # the algorithm a run ran (a report puts a sweep's variant names in its algorithm column)
    frame["ran"] = frame["controller"].fillna(frame["algorithm"]) if "controller" in frame else frame["algorithm"]
    frame["completion"] = frame["completion_time_s"].fillna(frame["time_limit_s"])
    over = frame["overrides"] if "overrides" in frame else pd.Series([None] * len(frame), index=frame.index)
    frame["is_argos"] = frame["harness"] == ARGOS
    frame["world"] = [world_of(o) for o in over]
    if "axis.variant" in frame:  # a sweep's variants of one world (an item switched, say)
        frame["world"] = [w if pd.isna(v) else f"{w} {v}" for w, v in zip(frame["world"], frame["axis.variant"])]
    seeds = int(frame["seed_index"].max()) + 1 if "seed_index" in frame else 0
    if "sweep" in frame and not (frame.loc[frame["is_argos"], "sweep"] == CALIBRATION_SWEEP).all():
        seeds = 0
    frame["half"] = [
        "all" if not seeds or math.isnan(i) else ("calibration" if i < seeds // 2 else "held-out")
        for i in frame.get("seed_index", pd.Series([math.nan] * len(frame), index=frame.index))
    ]
    return frame


def _fraction(rows: pd.DataFrame, k: int) -> np.ndarray:
    return np.array([np.nan if t[k] is None else t[k] for t in rows["fraction_times_s"]], dtype=float)


def compare(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per distribution, world of ours and half: our world against ARGoS."""
    frame = _prepare(frame)
    rng = np.random.default_rng(BOOT_SEED)
    argos = frame[frame["is_argos"]].drop_duplicates(PAIR_KEY).set_index(PAIR_KEY)
    ours = frame[~frame["is_argos"]]
    out = []
    for (dist, world, half, alg), g in ours.groupby(["distribution", "world", "half", "ran"], sort=True):
        g = g.drop_duplicates(PAIR_KEY).set_index(PAIR_KEY)
        common = g.index.intersection(argos.index)
        if not len(common):
            continue
        a, b = g.loc[common], argos.loc[common]
        x, y = a["completion"].to_numpy(float), b["completion"].to_numpy(float)
        ratio, lo, hi = stats.paired_ratio_ci(x, y, rng)
        row = {
            "distribution": dist,
            "world": world if alg == "cpfa" else f"{world} ({alg})",
            "half": half,
            "pairs": len(common),
            "censored_ours": int(a["censored"].sum()),
            "censored_argos": int(b["censored"].sum()),
            "median_ours_s": float(np.median(x)),
            "median_argos_s": float(np.median(y)),
            "ratio": ratio,
            "ratio_lo": lo,
            "ratio_hi": hi,
            "p": stats.mann_whitney_p(x, y),
            "a12": stats.vargha_delaney_a12(x, y),
            "speed_ours": float(np.median(a["sim_time_s"] / a["wall_s"])),
            "speed_argos": float(np.median(b["sim_time_s"] / b["wall_s"])),
        }
        for name, k in FRACTIONS.items():
            fx, fy = _fraction(a, k), _fraction(b, k)
            row[f"ratio_{name}"] = float(np.nanmedian(fx) / np.nanmedian(fy))
        row["meets_target"] = meets_target(row)
        out.append(row)
    return pd.DataFrame(out)


def meets_target(row: dict) -> bool:
    return (
        RATIO_WITHIN[0] <= row["ratio"] <= RATIO_WITHIN[1]
        and CI_WITHIN[0] <= row["ratio_lo"]
        and row["ratio_hi"] <= CI_WITHIN[1]
        and all(abs(row[f"ratio_{name}"] - 1) <= FRACTION_WITHIN for name in FRACTIONS)
    )


HEAD = [
    "distribution",
    "world",
    "half",
    "pairs",
    "cens (ours/ARGoS)",
    "median ours",
    "median ARGoS",
    "ratio [95% CI]",
    "p",
    "A12",
    "50%",
    "80%",
    "90%",
    "target",
    "speed ours",
    "speed ARGoS",
]


def cells(r) -> list[str]:
    return [
        r["distribution"],
        r["world"],
        r["half"],
        str(r["pairs"]),
        f"{r['censored_ours']}/{r['censored_argos']}",
        f"{r['median_ours_s']:.0f}",
        f"{r['median_argos_s']:.0f}",
        f"{r['ratio']:.2f} [{r['ratio_lo']:.2f}-{r['ratio_hi']:.2f}]",
        f"{r['p']:.2g}",
        f"{r['a12']:.2f}",
        *(f"{r[f'ratio_{name}']:.2f}" for name in FRACTIONS),
        "met" if r["meets_target"] else "not met",
        f"{r['speed_ours']:.0f}",
        f"{r['speed_argos']:.0f}",
    ]


def markdown(table: pd.DataFrame, title: str) -> str:
    lines = [
        f"# {title}: our world against ARGoS",
        "",
        "Completion time in simulated seconds on the same layouts; censored runs count at the "
        "time limit. Ratio = median(ours) / median(ARGoS) with a paired bootstrap 95 % CI; "
        "p = Mann-Whitney U; A12 < 0.5 means ours is faster. 50/80/90 % = the same ratio of "
        "median times to collect that share. Target: ratio within 0.9-1.1, its CI within "
        "0.85-1.15 and the 50/80/90 % ratios within 15 %. Speed = median simulated seconds a "
        "wall second of each run (the two sides measured when each was run).",
        "",
        "| " + " | ".join(HEAD) + " |",
        "|" + "---|" * len(HEAD),
    ]
    lines += ["| " + " | ".join(cells(r)) + " |" for _, r in table.iterrows()]
    return "\n".join(lines) + "\n"


def rich_table(table: pd.DataFrame, title: str):
    from rich.table import Table

    t = Table(title=f"{title}: our world against ARGoS")
    for c in HEAD:
        t.add_column(c, justify="right")
    for _, r in table.iterrows():
        t.add_row(*cells(r))
    return t
