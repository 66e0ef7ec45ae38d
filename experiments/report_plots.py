"""``forage report``'s pictures: completion times by configuration and by axis, the
time of each 10 % interval, and the grids' coverage, one PNG each."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from experiments.report import algorithms, config_columns, intervals

COLOURS = {"cpfa": "#d62728", "gcfa": "#1f77b4", "gcfa_plus": "#2ca02c", "plus": "#2ca02c"}
AXIS_LABELS = {"axis.resources": "number of resources", "axis.arena_m": "arena side (m)"}


def plots(frame: pd.DataFrame, out_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    algs = algorithms(frame)
    numeric = [
        c
        for c in config_columns(frame)
        if c != "axis.distribution" and pd.api.types.is_numeric_dtype(frame[c]) and frame[c].nunique() > 1
    ]
    made = []
    if len(numeric) == 1:  # several numeric axes: one figure per value of the others is too many
        made += _completion_vs_axis(plt, frame, numeric[0], algs, out_dir)
    if not numeric and "axis.distribution" in frame:  # no numeric axis: one box plot
        made.append(_completion_by_distribution(plt, frame, algs, out_dir))
    keys = config_columns(frame) or ["distribution"]
    for conf, sub in frame.groupby(keys):
        conf = conf if isinstance(conf, tuple) else (conf,)
        tag = "_".join(f"{v:g}" if isinstance(v, float) else str(v) for v in conf)
        made.append(_intervals_plot(plt, sub, keys, conf, algs, out_dir / f"intervals_{tag}.png"))
        grids = {alg: sub[(sub["algorithm"] == alg)].get("final_visits", pd.Series()).dropna() for alg in algs}
        if all(len(g) for g in grids.values()):
            made.append(_grid_plot(plt, grids, algs, out_dir / f"grid_{tag}.png"))
    return made


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _boxes(ax, data_by_alg: dict[str, list], positions, labels) -> None:
    """One box per algorithm at each position, side by side, in each algorithm's colour."""
    algs = list(data_by_alg)
    width = 0.8 / len(algs)
    for j, alg in enumerate(algs):
        pos = np.arange(len(positions)) + (j - (len(algs) - 1) / 2) * width
        bp = ax.boxplot(data_by_alg[alg], positions=pos, widths=width * 0.9, patch_artist=True)
        for patch in bp["boxes"]:
            patch.set_facecolor(COLOURS.get(alg, "#7f7f7f"))
            patch.set_alpha(0.6)
        ax.plot([], [], color=COLOURS.get(alg, "#7f7f7f"), lw=6, alpha=0.6, label=alg.upper())
    ax.set_xticks(np.arange(len(positions)), labels)
    ax.legend()


def _completion_boxes(ax, groups, labels, algs) -> None:
    data = {alg: [g[g["algorithm"] == alg]["completion"].to_numpy() for g in groups] for alg in algs}
    _boxes(ax, data, groups, labels)
    ax.set_ylabel("time to collect all resources (s)")


def _completion_vs_axis(plt, frame, axis: str, algs, out_dir: Path) -> list[Path]:
    label = AXIS_LABELS.get(axis, axis.removeprefix("axis."))
    splits = (
        frame.groupby("axis.distribution") if "axis.distribution" in frame else [(frame["distribution"].iloc[0], frame)]
    )
    made = []
    for dist, sub in splits:
        values = sorted(sub[axis].unique())
        fig, ax = plt.subplots(figsize=(7, 4))
        _completion_boxes(ax, [sub[sub[axis] == v] for v in values], [f"{v:g}" for v in values], algs)
        ax.set_xlabel(label)
        ax.set_title(f"completion time vs {label} ({dist})")
        made.append(_save(plt, fig, out_dir / f"completion_vs_{axis.removeprefix('axis.')}_{dist}.png"))
    return made


def _completion_by_distribution(plt, frame, algs, out_dir: Path) -> Path:
    dists = sorted(frame["axis.distribution"].unique())
    fig, ax = plt.subplots(figsize=(max(7, 1.2 * len(algs) * len(dists)), 4))
    _completion_boxes(ax, [frame[frame["axis.distribution"] == d] for d in dists], dists, algs)
    first = frame.iloc[0]
    what = ", ".join(
        f"{label}{first[c]:g}{unit}"
        for c, label, unit in (("arena_m", "", " m"), ("resources", "N=", ""), ("robots", "", " robots"))
        if c in frame
    )
    ax.set_title(f"completion time by distribution ({what})")
    return _save(plt, fig, out_dir / "completion_by_distribution.png")


def _intervals_plot(plt, sub, keys, conf, algs, path: Path) -> Path:
    first = sub.iloc[0]
    what = ", ".join(f"{k.removeprefix('axis.')}={v}" for k, v in zip(keys, conf))
    fig, ax = plt.subplots(figsize=(8, 4))
    data = {}
    for alg in algs:
        iv = intervals(sub[sub["algorithm"] == alg])
        data[alg] = [col[~np.isnan(col)] for col in iv.T]
    _boxes(ax, data, range(10), [f"{10 * k}-{10 * k + 10}%" for k in range(10)])
    ax.tick_params(axis="x", labelsize=7)
    ax.set_ylabel("time for the interval (s)")
    ax.set_title(
        f"time per 10 % interval: {what} ({first['distribution']}, N={first['resources']}, {first['arena_m']:g} m)",
        fontsize=9,
    )
    return _save(plt, fig, path)


def _grid_plot(plt, grids, algs, path: Path) -> Path:
    fig, axes = plt.subplots(1, len(algs), figsize=(4 * len(algs), 3.6))
    for ax, alg in zip(np.atleast_1d(axes), algs):
        stack = np.array([np.asarray(v, float) for v in grids[alg]])
        n = int(round(math.sqrt(stack.shape[1])))
        mean = stack.mean(axis=0).reshape(n, n).T  # [iy, ix]: north up
        if not mean.any():  # CPFA uploads no visits: there is no grid to show
            ax.text(
                0.5, 0.5, f"{alg.upper()} keeps no\nvisitation grid", ha="center", va="center", transform=ax.transAxes
            )
            ax.set_axis_off()
            continue
        im = ax.imshow(mean, origin="lower", cmap="Reds")
        ax.set_title(f"{alg.upper()}: mean final visits")
        fig.colorbar(im, ax=ax, shrink=0.8)
    return _save(plt, fig, path)
