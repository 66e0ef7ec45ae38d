import math

import numpy as np
import pytest

from robot_agent import motion


def test_the_nine_cells_go_counter_clockwise_from_the_centre():
    assert motion.block_cells((5, 5), 14) == [(5, 5), (6, 5), (6, 6), (5, 6), (4, 6), (4, 5), (4, 4), (5, 4), (6, 4)]
    assert motion.block_order((5, 5), 3, 14) == motion.block_cells((5, 5), 14)


def test_spiral_is_the_point_then_eight_around_it_from_east():
    pts = motion.spiral_points(0.0, 0.0, 0.5, 6.9)
    assert len(pts) == 9 and pts[0] == (0.0, 0.0)
    angles = [math.atan2(y, x) % (2 * math.pi) for x, y in pts[1:]]
    assert angles == pytest.approx([k * math.pi / 4 for k in range(8)])
    assert all(math.hypot(x, y) == pytest.approx(0.5) for x, y in pts[1:])


def test_spiral_points_outside_the_forage_range_are_skipped():
    pts = motion.spiral_points(6.8, 0.0, 0.5, 6.915)
    assert all(abs(x) <= 6.915 and abs(y) <= 6.915 for x, y in pts)
    assert len(pts) == 6  # the east, north-east and south-east points fall outside


def test_cell_bounds_clip_to_the_forage_range():
    assert motion.cell_bounds(0, 0, 14.0, 1.0, 6.915) == (-6.915, -6.915, -6.0, -6.0)
    assert motion.cell_bounds(7, 7, 14.0, 1.0, 6.915) == (0.0, 0.0, 1.0, 1.0)


def test_wall_points_lie_on_the_forage_boundary_of_all_four_walls():
    rng = np.random.default_rng(0)
    pts = [motion.wall_point(6.915, rng) for _ in range(400)]
    assert all(max(abs(x), abs(y)) == pytest.approx(6.915) for x, y in pts)
    walls = {("E" if x == 6.915 else "W" if x == -6.915 else "N" if y == 6.915 else "S") for x, y in pts}
    assert walls == {"E", "W", "N", "S"}
    along = [y if abs(x) == 6.915 else x for x, y in pts]
    assert min(along) < -5 and max(along) > 5  # uniform along the wall


def test_poisson_cdf():
    assert motion.poisson_cdf(0, 2.0) == pytest.approx(math.exp(-2))
    assert motion.poisson_cdf(2, 2.0) == pytest.approx(math.exp(-2) * (1 + 2 + 2))
    assert motion.poisson_cdf(50, 1.376) == pytest.approx(1.0)


def test_informed_turns_narrow_to_the_uninformed_walk():
    rng = np.random.default_rng(0)
    sigma = math.radians(3.67)
    early = [abs(motion.informed_turn("spread", sigma, 0.28, 0, rng)) for _ in range(2000)]
    late = [abs(motion.informed_turn("spread", sigma, 0.28, 60, rng)) for _ in range(2000)]
    assert np.mean(early) > 1.0 and np.mean(late) < 0.1
    # looping: the mean turn sweeps from a full circle (wrapped: ~0) towards w
    mid = [motion.informed_turn("looping", sigma, 0.346, 4, rng) for _ in range(500)]
    assert np.mean(mid) == pytest.approx(2 * math.pi * math.exp(-0.346 * 4), abs=0.02)
    assert abs(motion.informed_turn("looping", sigma, 0.346, 0, rng)) < 3 * sigma  # full circle


def test_walk_steps_reflect_off_the_forage_range():
    (tx, ty), h = motion.step_target(6.9, 0.0, 0.0, 0.08, 6.915)
    assert tx < 6.9 and abs(ty) < 1e-9 and abs(abs(h) - math.pi) < 1e-9


def test_gates_are_global_multiples():
    assert motion.next_multiple(0, 8) == 8
    assert motion.next_multiple(8, 8) == 16
    assert motion.next_multiple(13, 80) == 80
