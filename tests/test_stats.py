import numpy as np
import pytest
from scipy import stats as sps

from experiments import stats


def test_a12_known_values():
    assert stats.vargha_delaney_a12([1, 2, 3], [4, 5, 6]) == 0.0
    assert stats.vargha_delaney_a12([4, 5, 6], [1, 2, 3]) == 1.0
    assert stats.vargha_delaney_a12([1, 2], [1, 2]) == 0.5
    assert stats.vargha_delaney_a12([1, 3], [2, 2]) == 0.5
    # A12 = U / (m n)
    a, b = [3, 7, 1, 9, 4], [2, 8, 6, 5]
    u = sps.mannwhitneyu(a, b).statistic
    assert stats.vargha_delaney_a12(a, b) == pytest.approx(u / 20)


def test_holm_known_example():
    # p = (0.01, 0.04, 0.03, 0.005), m = 4: sorted 0.005*4, 0.01*3, 0.03*2, 0.04*1
    assert stats.holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert stats.holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])


def test_mann_whitney_p_separated_samples():
    assert stats.mann_whitney_p(list(range(10)), list(range(100, 110))) < 0.001
    assert stats.mann_whitney_p([1, 2, 3, 4], [1, 2, 3, 4]) == pytest.approx(1.0)


def test_bootstrap_cis_cover_the_truth():
    rng = np.random.default_rng(0)
    x = rng.normal(100, 10, 400)
    lo, hi = stats.bootstrap_median_ci(x, np.random.default_rng(1))
    assert lo < 100 < hi and hi - lo < 5
    ratio, lo, hi = stats.paired_ratio_ci(x * 0.8, x, np.random.default_rng(2))
    assert ratio == pytest.approx(0.8) and lo <= 0.8 <= hi


def test_the_unpaired_ratio_ci_covers_the_truth_and_is_wider_than_the_paired_one():
    x = np.random.default_rng(0).normal(100, 10, 400)
    y = np.random.default_rng(3).normal(125, 12.5, 300)  # another sample: medians 100 and 125
    ratio, lo, hi = stats.ratio_ci(x, y, np.random.default_rng(4))
    assert ratio == pytest.approx(np.median(x) / np.median(y)) and lo < 0.8 < hi and hi - lo < 0.1
    # the same samples paired would keep their common noise out of the interval
    _, p_lo, p_hi = stats.paired_ratio_ci(x * 0.8, x, np.random.default_rng(5))
    _, u_lo, u_hi = stats.ratio_ci(x * 0.8, x, np.random.default_rng(5))
    assert p_hi - p_lo < u_hi - u_lo
