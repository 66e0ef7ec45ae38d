import numpy as np
import pytest

from world import distributions as D

HALF = 7 - 0.085


def check_layout(pts, n, half=HALF):
    assert pts.shape == (n, 2)
    assert np.all(np.abs(pts) <= half + 1e-9)
    assert np.all(np.hypot(pts[:, 0], pts[:, 1]) >= D.NEST_CLEARANCE_M)
    d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert d.min() >= D.MIN_SPACING_M - 1e-9


@pytest.mark.parametrize("dist", ["random", "clustered", "powerlaw"])
@pytest.mark.parametrize("n", [16, 32, 48, 64, 80])
def test_counts_bounds_spacing_and_nest_clearance(dist, n):
    for seed in range(3):
        check_layout(D.place(dist, n, HALF, np.random.default_rng(seed)), n)


def test_small_arena_too():
    check_layout(D.place("random", 48, 4 - 0.085, np.random.default_rng(1)), 48, 4 - 0.085)
    check_layout(D.place("powerlaw", 48, 4 - 0.085, np.random.default_rng(1)), 48, 4 - 0.085)


def test_clustered_48_is_four_4x3_lattices():
    pts = D.place("clustered", 48, HALF, np.random.default_rng(0))
    for c in range(4):
        cl = pts[c * 12 : (c + 1) * 12]
        xs = np.unique(np.round(cl[:, 0] - cl[:, 0].min(), 6))
        ys = np.unique(np.round(cl[:, 1] - cl[:, 1].min(), 6))
        assert len(xs) == 4 and len(ys) == 3
        assert np.allclose(np.diff(xs), D.CLUSTER_SPACING_M)


def test_powerlaw_levels():
    shapes, sizes = D.powerlaw_clusters(48)
    assert sizes == [16] + [4] * 4 + [1] * 16
    assert shapes[0] == (4, 4) and shapes[1] == (2, 2)
    shapes, sizes = D.powerlaw_clusters(80)
    assert sum(sizes) == 80
    # 80 -> 20 items per level of 8x8, 4x4, 2x2 and single clusters
    side = {s[0] for s in shapes}
    assert side == {8, 4, 2, 1}
    by_side = {k: sum(n for (c, _), n in zip(shapes, sizes) if c == k) for k in side}
    assert by_side == {8: 20, 4: 20, 2: 20, 1: 20}
    for n in range(16, 81, 8):
        assert sum(D.powerlaw_clusters(n)[1]) == n


def test_layout_depends_only_on_the_generator():
    a = D.place("powerlaw", 48, HALF, np.random.default_rng(5))
    b = D.place("powerlaw", 48, HALF, np.random.default_rng(5))
    assert np.array_equal(a, b)


def test_impossible_placement_is_a_clear_error():
    with pytest.raises(D.PlacementError, match="resources"):
        D.place("random", 5000, 1.0, np.random.default_rng(0))
