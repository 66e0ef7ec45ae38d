"""Statistics for algorithm comparisons, paired and not: bootstrap CIs, Mann-Whitney U, A12, Holm."""

from __future__ import annotations

import numpy as np
from scipy import stats as sps


def bootstrap_median_ci(x, rng: np.random.Generator, n_boot: int = 5000, level: float = 0.95):
    x = np.asarray(x, dtype=float)
    idx = rng.integers(0, len(x), size=(n_boot, len(x)))
    meds = np.median(x[idx], axis=1)
    a = (1 - level) / 2
    return float(np.quantile(meds, a)), float(np.quantile(meds, 1 - a))


def paired_ratio_ci(a, b, rng: np.random.Generator, n_boot: int = 5000, level: float = 0.95):
    """Ratio of medians median(a) / median(b), resampling seeds (pairs) together."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    idx = rng.integers(0, len(a), size=(n_boot, len(a)))
    ratios = np.median(a[idx], axis=1) / np.median(b[idx], axis=1)
    q = (1 - level) / 2
    return float(np.median(a) / np.median(b)), float(np.quantile(ratios, q)), float(np.quantile(ratios, 1 - q))


def ratio_ci(a, b, rng: np.random.Generator, n_boot: int = 5000, level: float = 0.95):
    """Ratio of medians median(a) / median(b) of independent samples, each resampled on its own."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    meds_a = np.median(a[rng.integers(0, len(a), size=(n_boot, len(a)))], axis=1)
    meds_b = np.median(b[rng.integers(0, len(b), size=(n_boot, len(b)))], axis=1)
    q = (1 - level) / 2
    ratios = meds_a / meds_b
    return float(np.median(a) / np.median(b)), float(np.quantile(ratios, q)), float(np.quantile(ratios, 1 - q))


def mann_whitney_p(a, b) -> float:
    return float(sps.mannwhitneyu(a, b, alternative="two-sided").pvalue)


def vargha_delaney_a12(a, b) -> float:
    """P(A > B) + 0.5 P(A = B): 0.5 is no effect; below 0.5 A tends to be smaller."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    gt = (a[:, None] > b[None, :]).sum()
    eq = (a[:, None] == b[None, :]).sum()
    return float((gt + 0.5 * eq) / (len(a) * len(b)))


def holm(pvalues) -> list[float]:
    """Holm-Bonferroni adjusted p-values, in the input order."""
    p = np.asarray(pvalues, float)
    order = np.argsort(p)
    m = len(p)
    adjusted = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, (m - rank) * p[i])
        adjusted[i] = min(1.0, running)
    return adjusted.tolist()
