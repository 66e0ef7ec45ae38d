"""Measures over time as tables and pictures: a record's ``series`` (world.sample_s,
world/series.py) as Parquet, a sweep's as one long table keyed by each trial's key, and
one measure over time for each group of a sweep (its median and IQR band).

``forage sim --series FILE`` and ``forage up --series FILE`` write a run's; ``forage
series RESULTS.parquet`` expands a sweep's (whose rows hold their series as JSON text);
``forage report RESULTS --over-time MEASURE`` draws one.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

KEYS = ("trial_key", "algorithm", "seed")  # what a sweep's series rows are joined on


class SeriesError(ValueError):
    """A run or a results file without measures over time."""


def of_record(record: dict[str, Any]) -> pd.DataFrame:
    """A run's series: one row a sample, with its algorithm and seed."""
    rows = record.get("series")
    if not rows:
        raise SeriesError("the run has no measures over time: set world.sample_s (e.g. --set world.sample_s=30)")
    return _counts_filled(pd.DataFrame(rows)).assign(algorithm=record["algorithm"], seed=record["seed"])


def _counts_filled(frame: pd.DataFrame) -> pd.DataFrame:
    """A state no robot was in at a sample counts 0 there, not missing; each sample's
    deliveries (rows of mixed types, no Parquet column) as JSON text."""
    states = [c for c in frame.columns if c.startswith("state.")]
    frame[states] = frame[states].fillna(0).astype("int64")
    if "deliveries" in frame:
        frame["deliveries"] = [d if isinstance(d, str) else json.dumps(d) for d in frame["deliveries"]]
    return frame


def write(record: dict[str, Any], path: str | Path) -> Path:
    of_record(record).to_parquet(path, index=False)
    return Path(path)


def of_sweep(frame: pd.DataFrame) -> pd.DataFrame:
    """A sweep's series, one row a sample of a trial, with the trial's key, algorithm,
    seed and axes (``axis.*``): it joins the sweep's rows on ``trial_key``."""
    if "series" not in frame or frame["series"].isna().all():
        raise SeriesError("the results hold no measures over time: set world.sample_s in the sweep's base")
    axes = [c for c in frame.columns if c.startswith("axis.")]
    parts = []
    for _, row in frame[frame["series"].notna()].iterrows():
        rows = json.loads(row["series"])
        parts.append(pd.DataFrame(rows).assign(**{c: row[c] for c in (*KEYS, *axes) if c in row}))
    return _counts_filled(pd.concat(parts, ignore_index=True))


def read(path: str | Path) -> pd.DataFrame:
    """The measures over time in a Parquet file: a run's (forage sim/up --series) as it
    is, a sweep's results expanded (``of_sweep``)."""
    frame = pd.read_parquet(path)
    return of_sweep(frame) if "series" in frame else frame


def over_time(series: pd.DataFrame, measure: str, out: str | Path, groups: list[str] | None = None) -> Path:
    """``measure`` against simulated time for each group (algorithm and axes): the
    median over its trials, and the band between their quartiles."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if measure not in series:
        known = ", ".join(c for c in series.columns if c not in (*KEYS, "time_s") and not c.startswith("axis."))
        raise SeriesError(f"no measure {measure!r} over time (there are: {known})")
    groups = groups or ["algorithm", *(c for c in series.columns if c.startswith("axis.") and c != "axis.algorithm")]
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110, layout="constrained")
    for name, g in series.groupby(groups, sort=True):
        name = name if isinstance(name, tuple) else (name,)
        by_time = g.groupby("time_s")[measure]
        t = np.array(sorted(g["time_s"].unique()))
        q1, med, q3 = (by_time.quantile(q).reindex(t).to_numpy() for q in (0.25, 0.5, 0.75))
        label = ", ".join(str(v) for v in name) + f" ({g['trial_key'].nunique() if 'trial_key' in g else 1} trials)"
        (line,) = ax.plot(t, med, lw=1.5, label=label)
        ax.fill_between(t, q1, q3, color=line.get_color(), alpha=0.2, lw=0)
    ax.set(xlabel="simulated time (s)", ylabel=measure, title=f"{measure} over time: median and IQR band")
    ax.legend(fontsize=8)
    out = Path(out)
    fig.savefig(out)
    plt.close(fig)
    return out
