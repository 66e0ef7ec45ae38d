import numpy as np
import pytest

from central_server.grid import VisitationGrid, select_block


def brute_block_sums(counts, side):
    n = counts.shape[0]
    return np.array(
        [[counts[i : i + side, j : j + side].sum() for j in range(n - side + 1)] for i in range(n - side + 1)]
    )


def test_cells_cover_the_arena_edges_included():
    g = VisitationGrid(14.0, 1.0)
    assert g.n == 14
    assert g.cell_of(-7.0, -7.0) == (0, 0)
    assert g.cell_of(7.0, 7.0) == (13, 13)
    assert g.cell_of(0.0, 0.0) == (7, 7)
    assert g.cell_of(-0.01, 0.5) == (6, 7)
    assert VisitationGrid(10.0, 3.0).n == 4  # a partial last cell


def test_counts_visits_and_reservations_apart():
    g = VisitationGrid(8.0, 1.0)
    g.add_visits([(1, 1), (1, 1), (2, 3)])
    g.reservations[4, 4] += 1
    assert g.visits[1, 1] == 2 and g.visits.sum() == 3
    assert g.counts[4, 4] == 1 and g.reservations.sum() == 1


def test_block_sums_match_brute_force():
    rng = np.random.default_rng(0)
    g = VisitationGrid(14.0, 1.0)
    g.visits[:] = rng.integers(0, 9, size=(14, 14))
    for side in (1, 3, 5):
        assert np.array_equal(g.block_sums(side), brute_block_sums(g.counts, side))


def test_selects_the_least_visited_block_at_an_edge():
    g = VisitationGrid(8.0, 1.0)
    g.visits[:] = 5
    g.visits[5:8, 0:3] = 0  # the south-east corner block is empty
    for seed in range(5):
        assert select_block(g, 3, np.random.default_rng(seed)) == (6, 1)


def test_ties_are_broken_uniformly_at_random():
    g = VisitationGrid(8.0, 1.0)  # all blocks tie: 6 x 6 candidates
    rng = np.random.default_rng(1)
    picks = [select_block(g, 3, rng) for _ in range(3600)]
    centres = {(i, j) for i in range(1, 7) for j in range(1, 7)}
    assert set(picks) == centres
    counts = np.array([picks.count(c) for c in sorted(centres)])
    assert counts.min() > 50 and counts.max() < 150  # about 100 each


def test_block_always_lies_inside_the_grid():
    g = VisitationGrid(14.0, 1.0)
    rng = np.random.default_rng(2)
    for _ in range(200):
        cx, cy = select_block(g, 3, rng)
        assert 1 <= cx <= 12 and 1 <= cy <= 12
        g.reservations[cx, cy] += 1


@pytest.mark.parametrize("n", [14, 56])
def test_block_selection_is_vectorised(n):
    g = VisitationGrid(float(n), 1.0)
    assert g.block_sums(3).shape == (n - 2, n - 2)
