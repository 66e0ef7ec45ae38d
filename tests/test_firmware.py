import math

import numpy as np

from protocol.scenario import Scenario
from world.firmware import Firmware

P = Scenario().params


def fw(n=1):
    return Firmware(n, P, np.random.default_rng(0))


def test_turns_in_place_before_driving():
    f = fw()
    f.set_point(0, (0.0, 1.0), 0.05)  # straight left of a body heading east
    speed, turn, arrived = f.step(1, np.array([0j]), np.array([0.0]), {})
    assert speed[0] == 0.0 and turn[0] == P.robot.turn_rate_rps and not arrived[0]


def test_drives_when_aligned_and_never_overshoots():
    f = fw()
    f.set_point(0, (0.005, 0.0), 0.001)
    speed, turn, _ = f.step(1, np.array([0j]), np.array([0.0]), {})
    assert 0 < speed[0] <= 0.005 / P.world.tick_s + 1e-9
    f.set_point(0, (5.0, 0.0), 0.05)
    speed, _, _ = f.step(2, np.array([0j]), np.array([0.05]), {})  # within 0.1 rad
    assert speed[0] == P.robot.speed_mps


def test_arrival_is_reported_once_and_stops_the_body():
    f = fw()
    f.set_point(0, (0.03, 0.0), 0.05)
    speed, turn, arrived = f.step(1, np.array([0j]), np.array([0.0]), {})
    assert arrived[0] and speed[0] == 0 and turn[0] == 0
    _, _, arrived = f.step(2, np.array([0j]), np.array([0.0]), {})
    assert not arrived[0]


def test_obstacle_ahead_turns_away_then_drives_straight():
    f = fw()
    f.set_point(0, (5.0, 0.0), 0.05)
    bearing = math.radians(20)  # obstacle ahead, slightly left
    speed, turn, _ = f.step(1, np.array([0j]), np.array([0.0]), {0: bearing})
    assert turn[0] < 0  # turns right, away from it
    assert f.avoid_until[0] > 1
    assert math.isclose(f.avoid_heading[0], -(math.pi / 2 - bearing))


def test_obstacles_behind_are_ignored():
    f = fw()
    f.set_point(0, (5.0, 0.0), 0.05)
    f.step(1, np.array([0j]), np.array([0.0]), {0: math.radians(120)})
    assert f.avoid_until[0] < 1


def test_no_set_point_no_motion():
    f = fw(2)
    speed, turn, arrived = f.step(1, np.array([0j, 1 + 1j]), np.zeros(2), {0: 0.0})
    assert not speed.any() and not turn.any() and not arrived.any()
