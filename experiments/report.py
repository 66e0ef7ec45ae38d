"""`forage report RESULTS.parquet`: statistics and Markdown tables of a sweep (and its plots).

Per configuration (the sweep's axes but the algorithm) and algorithm: median,
IQR and mean completion time, censored trials (counted at the time limit and
shown, never dropped), and the time as a multiple of the oracle lower bound.
Against the baseline (CPFA): time saved, the ratio of medians with a paired
bootstrap CI, Mann-Whitney U p (Holm-corrected across configurations) and
Vargha-Delaney A12; and the time of each 10 % interval (the paper's Table III).

Long because the statistics and their two renderings (Markdown and rich) share one
table's columns; the pictures are experiments.report_plots'.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from experiments import fidelity, rate_report, stats
from experiments.bases import bases, label

BASELINE = "cpfa"
REFERENCE = "gcfa"  # the faithful GCFA: a second yardstick for strategies built on it
BOOT_SEED = 20260101  # the bootstrap's own generator, fixed so a report is reproducible


# what a results file of forage sweep holds at the least (a report reads these)
NEEDED = ("algorithm", "seed", "completion_time_s", "time_limit_s", "censored", "fraction_times_s", "oracle_s")


class ResultsError(ValueError):
    """A file that is no results file, or one a report cannot use."""


def load(path: str | Path) -> pd.DataFrame:
    try:
        frame = pd.read_parquet(path)
    except FileNotFoundError:
        raise ResultsError(f"{path}: not found") from None
    except Exception as exc:  # pyarrow's errors for a file that is not Parquet vary by version
        raise ResultsError(f"{path}: not a Parquet results file ({type(exc).__name__})") from None
    if frame.empty:
        raise ResultsError(f"{path}: no rows")
    if "completion_time_s" not in frame or "time_limit_s" not in frame:
        raise ResultsError(f"{path}: not a results file of forage sweep (no completion_time_s or time_limit_s column)")
    frame["completion"] = frame["completion_time_s"].fillna(frame["time_limit_s"])
    frame["source"] = Path(path).name
    if fidelity.only_argos(frame) and "oracle_s" not in frame:
        frame["oracle_s"] = math.nan  # ARGoS's records have no oracle bound: its column is empty
    if "axis.variant" in frame:  # variants are what is compared: they take the algorithm's place
        frame["controller"] = frame["algorithm"]
        frame["algorithm"] = frame["axis.variant"]
    return frame


def config_columns(frame: pd.DataFrame) -> list[str]:
    return [c for c in frame.columns if c.startswith("axis.") and c not in ("axis.algorithm", "axis.variant")]


def algorithms(frame: pd.DataFrame) -> list[str]:
    if "variant_rank" in frame:  # the sweep file's order
        ranks = frame.groupby("algorithm")["variant_rank"].min()
        return sorted(ranks.index, key=lambda a: (a != BASELINE, ranks[a]))
    algs = sorted(frame["algorithm"].unique())
    return sorted(algs, key=lambda a: (a != BASELINE, a))


def intervals(frame: pd.DataFrame) -> np.ndarray:
    """Per row, the ten 10 % interval durations (NaN where not reached)."""
    times = np.array([[np.nan if t is None else t for t in row] for row in frame["fraction_times_s"]], dtype=float)
    times = times.reshape(len(frame), 10)  # (0, 10) for no rows: an algorithm absent from a configuration
    return np.diff(np.hstack([np.zeros((len(times), 1)), times]), axis=1)


def _median_reached(durations: np.ndarray) -> float:
    """The median of the trials that reached it; NaN when none did (no warning)."""
    reached = durations[~np.isnan(durations)]
    return float(np.median(reached)) if len(reached) else math.nan


def _x(value: float) -> str:
    return "–" if math.isnan(value) else f"{value:.1f}"


def _s(value: float) -> str:
    return "–" if math.isnan(value) else f"{value:.0f}"


NONE_FINISHED = "none finished: every trial censored at the time limit"


def summarise(frame: pd.DataFrame) -> pd.DataFrame:
    rng = np.random.default_rng(BOOT_SEED)
    cols = config_columns(frame)
    groups = frame.groupby(cols, dropna=False, sort=True) if cols else [((), frame)]
    out = []
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        conf = dict(zip(cols, key))
        base = _finishing(g[g["algorithm"] == BASELINE].set_index("seed"))
        ref = _finishing(g[g["algorithm"] == REFERENCE].set_index("seed"))
        for alg in algorithms(g):
            a = g[g["algorithm"] == alg].set_index("seed")
            t = a["completion"].to_numpy()
            iv = intervals(a)
            row = {
                **{c.removeprefix("axis."): v for c, v in conf.items()},
                "algorithm": alg,
                "n": len(a),
                "censored": int(a["censored"].sum()),
                "finished": int((~a["censored"].astype(bool)).sum()),
                "median_s": float(np.median(t)),
                "q1_s": float(np.quantile(t, 0.25)),
                "q3_s": float(np.quantile(t, 0.75)),
                "mean_s": float(np.mean(t)),
                "oracle_x": float(np.median(a["completion"] / a["oracle_s"])),
                "i80_90_s": _median_reached(iv[:, 8]),
                "i90_100_s": _median_reached(iv[:, 9]),
                "intervals_s": [_median_reached(iv[:, k]) for k in range(10)],
            }
            if alg != BASELINE and len(base) and row["finished"]:
                row.update(_paired(a, base, rng, ""))
            if alg not in (BASELINE, REFERENCE) and len(ref) and row["finished"]:
                row.update(_paired(a, ref, rng, "_ref"))
            out.append(row)
    table = pd.DataFrame(out)
    for p, holm in (("p", "p_holm"), ("p_ref", "p_ref_holm")):
        if p in table:
            mask = table[p].notna()
            table.loc[mask, holm] = stats.holm(table.loc[mask, p].tolist())
    return table


def _finishing(runs: pd.DataFrame) -> pd.DataFrame:
    """``runs``, or none of them when not one finished: times that are all the time
    limit say nothing of how fast an algorithm is, so nothing is compared with them."""
    return runs if (~runs["censored"].astype(bool)).any() else runs.iloc[:0]


def _paired(a: pd.DataFrame, other: pd.DataFrame, rng, suffix: str) -> dict:
    """``a`` against ``other`` on their common seeds: ratio of medians with a paired
    bootstrap CI, Mann-Whitney p and A12, each key ending in ``suffix``."""
    common = a.index.intersection(other.index)
    x = a.loc[common, "completion"].to_numpy()
    y = other.loc[common, "completion"].to_numpy()
    ratio, lo, hi = stats.paired_ratio_ci(x, y, rng)
    return {
        f"saved{suffix}_s": float(np.median(y) - np.median(x)),
        f"ratio{suffix}": ratio,
        f"ratio{suffix}_lo": lo,
        f"ratio{suffix}_hi": hi,
        f"p{suffix}": stats.mann_whitney_p(x, y),
        f"a12{suffix}": stats.vargha_delaney_a12(x, y),
        f"pairs{suffix}": len(common),
    }


def markdown(table: pd.DataFrame, title: str) -> str:
    conf = [c for c in table.columns if c not in SUMMARY_COLUMNS]
    lines = [
        f"# {title}",
        "",
        "Completion time in simulated seconds; censored trials count at the time limit. "
        "Ratio = median(algorithm) / median(CPFA) with a paired bootstrap 95 % CI; "
        "p = Mann-Whitney U, Holm-corrected across configurations; A12 < 0.5 means "
        "faster than CPFA; oracle x = completion / oracle lower bound (median).",
        "",
    ]
    with_ref = "ratio_ref" in table
    if with_ref:
        lines[-2] += " vs GCFA: the same against the faithful GCFA (its own Holm correction)."
    head = conf + [
        "algorithm",
        "n",
        "cens",
        "median",
        "IQR",
        "mean",
        "oracle x",
        "saved",
        "ratio [95% CI]",
        "p (Holm)",
        "A12",
    ]
    head += ["vs GCFA [95% CI]", "p (Holm)", "A12"] if with_ref else []
    head += ["80-90%", "90-100%"]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    for _, r in table.iterrows():
        if not r["finished"]:
            cells = [str(r[c]) for c in conf] + [r["algorithm"], str(r["n"]), str(r["censored"]), NONE_FINISHED]
            lines.append("| " + " | ".join(cells + [""] * (len(head) - len(cells))) + " |")
            continue
        cells = [str(r[c]) for c in conf] + [
            r["algorithm"],
            str(r["n"]),
            str(r["censored"]),
            f"{r['median_s']:.0f}",
            f"{r['q1_s']:.0f}-{r['q3_s']:.0f}",
            f"{r['mean_s']:.0f}",
            _x(r["oracle_x"]),
        ]
        if isinstance(r.get("ratio"), float) and not math.isnan(r.get("ratio")):
            cells += [
                f"{r['saved_s']:.0f}",
                f"{r['ratio']:.2f} [{r['ratio_lo']:.2f}-{r['ratio_hi']:.2f}]",
                f"{r['p_holm']:.2g}",
                f"{r['a12']:.2f}",
            ]
        else:
            cells += ["", "", "", ""]
        if with_ref and isinstance(r.get("ratio_ref"), float) and not math.isnan(r["ratio_ref"]):
            cells += [
                f"{r['ratio_ref']:.2f} [{r['ratio_ref_lo']:.2f}-{r['ratio_ref_hi']:.2f}]",
                f"{r['p_ref_holm']:.2g}",
                f"{r['a12_ref']:.2f}",
            ]
        elif with_ref:
            cells += ["", "", ""]
        cells += [_s(r["i80_90_s"]), _s(r["i90_100_s"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


SUMMARY_COLUMNS = {
    "algorithm",
    "n",
    "censored",
    "median_s",
    "q1_s",
    "q3_s",
    "mean_s",
    "oracle_x",
    "i80_90_s",
    "i90_100_s",
    "intervals_s",
    "saved_s",
    "ratio",
    "ratio_lo",
    "ratio_hi",
    "p",
    "a12",
    "pairs",
    "p_holm",
    "ratio_ref",
    "ratio_ref_lo",
    "ratio_ref_hi",
    "p_ref",
    "a12_ref",
    "p_ref_holm",
    "saved_ref_s",
    "pairs_ref",
    "finished",
}


def rich_table(table: pd.DataFrame, title: str):
    from rich.table import Table

    conf = [c for c in table.columns if c not in SUMMARY_COLUMNS]
    t = Table(title=title)
    for c in conf + ["alg", "n", "cens", "median", "IQR", "oracle x", "ratio [CI]", "p Holm", "A12", "90-100%"]:
        t.add_column(c, justify="right")
    for _, r in table.iterrows():
        if not r["finished"]:
            t.add_row(*[str(r[c]) for c in conf], r["algorithm"], str(r["n"]), str(r["censored"]), NONE_FINISHED)
            continue
        has = isinstance(r.get("ratio"), float) and not math.isnan(r.get("ratio"))
        t.add_row(
            *[str(r[c]) for c in conf],
            r["algorithm"],
            str(r["n"]),
            str(r["censored"]),
            f"{r['median_s']:.0f}",
            f"{r['q1_s']:.0f}-{r['q3_s']:.0f}",
            _x(r["oracle_x"]),
            f"{r['ratio']:.2f} [{r['ratio_lo']:.2f}-{r['ratio_hi']:.2f}]" if has else "",
            f"{r['p_holm']:.2g}" if has else "",
            f"{r['a12']:.2f}" if has else "",
            _s(r["i90_100_s"]),
        )
    return t


def report(paths, out_dir: str | Path | None = None, make_plots: bool = True):
    """Report one results file, or several read as one (e.g. ours beside ARGoS's runs).
    With ARGoS runs among ours, the report compares the simulators (experiments.fidelity);
    ARGoS runs alone are reported as any sweep's, algorithm against algorithm."""
    paths = [Path(p) for p in ([paths] if isinstance(paths, str | Path) else paths)]
    frame, twice = once_each(pd.concat([load(p) for p in paths], ignore_index=True))
    failed = int(frame["error"].notna().sum()) if "error" in frame else 0
    if failed:
        frame = frame[frame["error"].isna()].reset_index(drop=True)
        if frame.empty:
            raise ResultsError(f"{', '.join(map(str, paths))}: every trial failed (see its error column)")
    simulators = fidelity.has_argos(frame) and not fidelity.only_argos(frame)
    missing = [c for c in NEEDED if c not in frame]
    if missing and not simulators:
        where = ", ".join(map(str, paths))
        raise ResultsError(f"{where}: not a results file of forage sweep (no {', '.join(missing)} column)")
    out = Path(out_dir) if out_dir else paths[0].with_suffix("")
    out.mkdir(parents=True, exist_ok=True)
    title = f"{frame['sweep'].dropna().iloc[0] if 'sweep' in frame else paths[0].stem}"
    if simulators:
        table = fidelity.compare(frame)
        (out / "report.md").write_text(fidelity.markdown(table, title))
        table.to_json(out / "summary.json", orient="records", indent=1)
        return table, out, []
    if twice:
        title += f" ({twice} runs given more than once, the same trial key, counted once)"
    if failed:
        title += f" ({failed} failed trials left out: see the file's error column)"
    frame, unpaired = common_seeds(frame)
    if unpaired:
        title += f" (only the seeds every algorithm of a configuration ran: {unpaired} runs of other seeds left out)"
    rates = rate_report.is_rate_sweep(frame)
    keys = bases(frame)
    if keys.nunique() > 1:
        return _by_base(frame, keys, title, out, make_plots and not rates, rates)
    table = _summarise_rates(frame) if rates else summarise(frame)
    (out / "report.md").write_text(rate_report.markdown(table, title) if rates else markdown(table, title))
    table.to_json(out / "summary.json", orient="records", indent=1)
    made = _plots(frame, out) if make_plots and not rates else []
    return table, out, made


def _summarise_rates(frame: pd.DataFrame) -> pd.DataFrame:
    """A sweep whose resources come back: its rates (experiments.rate_report)."""
    return rate_report.summarise(frame, config_columns(frame), algorithms(frame), BASELINE, BOOT_SEED)


def once_each(frame: pd.DataFrame) -> tuple[pd.DataFrame, int]:
    """Each trial once, and how many runs were repeats of one already read: the same
    results file given twice (or a copy of it) would otherwise count every trial twice.
    A trial is its key in its harness, and in a sweep of variants its variant (twin
    variants of one scenario share a run's key)."""
    if "trial_key" not in frame:
        return frame, 0
    identity = [c for c in ("trial_key", "harness", "axis.variant") if c in frame]
    repeat = frame.duplicated(identity)
    return frame[~repeat].reset_index(drop=True), int(repeat.sum())


def common_seeds(frame: pd.DataFrame) -> tuple[pd.DataFrame, int]:
    """The runs of the seeds that every algorithm of their configuration ran, and how many
    runs were left out: medians over different layouts would not compare the algorithms."""
    cols = config_columns(frame)
    keep = pd.Series(True, index=frame.index)
    for _, g in frame.groupby(cols, dropna=False) if cols else [((), frame)]:
        seeds = [set(a["seed"]) for _, a in g.groupby("algorithm")]
        common = set.intersection(*seeds)
        keep[g.index] = g["seed"].isin(common)
    return frame[keep].reset_index(drop=True), int((~keep).sum())


def _by_base(frame: pd.DataFrame, keys: pd.Series, title: str, out: Path, make_plots: bool, rates: bool = False):
    """Runs on different bases: a table (and plots) for each, never one pooled table. The
    returned table has a ``base`` column naming each one by what sets it apart."""
    decoded = {k: json.loads(k) for k in dict.fromkeys(keys)}
    labels = {k: label(b, [o for j, o in decoded.items() if j != k]) for k, b in decoded.items()}
    note = (
        f"These runs hold {len(decoded)} different scenarios (beyond the sweeps' axes), "
        "so they are not pooled: one table each."
    )
    parts, tables, made = [note], [], []
    for i, (k, name) in enumerate(labels.items(), 1):
        sub = frame[keys == k]
        table = _summarise_rates(sub) if rates else summarise(sub)
        files = " + ".join(dict.fromkeys(sub["source"]))
        text = (rate_report.markdown if rates else markdown)(table, f"{title}: {name} (from {files})")
        parts.append(text.replace("# ", "## ", 1))
        tables.append(table.assign(base=name, files=files))
        if make_plots:
            (out / f"base-{i}").mkdir(exist_ok=True)
            made += _plots(sub, out / f"base-{i}")
    table = pd.concat(tables, ignore_index=True)
    (out / "report.md").write_text(f"# {title}\n\n" + "\n\n".join(parts))
    table.to_json(out / "summary.json", orient="records", indent=1)
    return table, out, made


def _plots(frame: pd.DataFrame, out: Path) -> list[Path]:
    from experiments.report_plots import plots  # (it imports this module's helpers)

    return plots(frame, out)
