"""The argos body moves as CPFA-ARGoS's BaseController does in ARGoS: timed turns and drives,
a movement's wheels kept one tick past its count, a new wheel speed acting a physics step
late (the figures ARGoS itself gave for these, scripts/argos), avoidance and the edge rule."""

import math

import numpy as np
import pytest

from protocol.scenario import Scenario
from world.argos_body import FORWARD, RIGHT, STOP, ArgosBody

SC = Scenario(preset="canonical").with_overrides(**{"world.profile": "argos"})
P = SC.params
W = P.robot.turn_rate_rps * P.world.tick_s  # radians a tick at full turn
HALF = SC.arena_m / 2 - P.world.forage_margin_m


def body():
    return ArgosBody(1, P, HALF)


def run(b, z, heading, ticks, obstacles=None):
    """Integrate one body for ``ticks`` ticks as the world does; per tick (speed, turn)."""
    out = []
    for t in range(1, ticks + 1):
        speed, turn, _ = b.step(t, np.array([z]), np.array([heading]), (obstacles or {}).get(t, {}))
        z += speed[0] * P.world.tick_s * complex(math.cos(heading), math.sin(heading))
        heading += turn[0] * P.world.tick_s
        out.append((speed[0], turn[0] * P.world.tick_s))
    return out, z, heading


def test_a_small_turn_lasts_its_count_and_one_tick_more_and_acts_a_physics_step_late():
    # 5.85 degrees to the left: ceil(16 x 0.105 x 5.85 / 8) = 2 ticks, so the wheels turn for 3
    b = body()
    b.set_point(0, (math.cos(math.radians(5.85)), math.sin(math.radians(5.85))), 0.05)
    steps, _, _ = run(b, 0j, 0.0, 6)
    turns = [round(t / W, 6) for _, t in steps]
    assert turns == [0, 0, 0.9, 1, 1, 0.1]  # rest, rest (plan, start), 3 ticks, the lag's tenth


def test_a_search_step_drives_nine_ticks_and_0_09_m_as_in_argos():
    b = body()
    b.set_point(0, (0.08, 0.0), 0.0)
    steps, z, _ = run(b, 0j, 0.0, 14)
    assert sum(1 for s, _ in steps if s > 0) == 10  # 9 ticks of wheels, then the lag's tenth
    assert z.real == pytest.approx(0.09) and z.imag == 0


def test_the_two_tick_turning_cycle_of_the_ideal_model_settles_with_the_physics_lag():
    # without the lag, errors of 5.85 and -6.43 degrees answer each other for ever
    b = body()
    target = 3 * complex(math.cos(math.radians(5.85)), math.sin(math.radians(5.85)))
    b.set_point(0, (target.real, target.imag), 0.05)
    steps, z, _ = run(b, 0j, 0.0, 400)
    assert abs(z - target) < 0.05


def test_an_obstacle_in_the_cone_drops_the_plan_for_a_turn_away_and_a_step():
    b = body()
    b.set_point(0, (5.0, 0.0), 0.05)
    run(b, 0j, 0.0, 4)  # now driving
    assert b.mode[0] == FORWARD
    b.step(5, np.array([0.02 + 0j]), np.array([0.0]), {0: math.radians(10)})
    assert b.mode[0] == RIGHT and b.stack[0] == [(FORWARD, P.search.step_m)]
    assert b.ticks[0] == math.ceil(16 * 0.105 * 47.5 / 8) - 1  # 37.5 + 10 degrees, one tick gone
    b2 = body()
    b2.set_point(0, (5.0, 0.0), 0.05)
    run(b2, 0j, 0.0, 4)
    b2.step(5, np.array([0.02 + 0j]), np.array([0.0]), {0: math.radians(-50)})
    assert b2.mode[0] == FORWARD  # outside the cone


def test_a_target_beyond_the_forage_range_becomes_the_body_itself_and_a_right_turn():
    b = body()
    at = complex(HALF - 0.01, 0.0)
    b.set_point(0, (HALF + 0.05, 0.0), 0.0, at=at)
    assert b.goal[0] == at and b.mode[0] == RIGHT
    assert b.ticks[0] == math.ceil(16 * 0.105 * 37.5 / 8)


def test_a_new_target_does_not_interrupt_a_movement_but_stop_does():
    b = body()
    b.set_point(0, (1.0, 0.0), 0.05)
    run(b, 0j, 0.0, 5)
    left = b.ticks[0]
    b.set_point(0, (0.0, 1.0), 0.05)
    assert b.mode[0] == FORWARD and b.ticks[0] == left
    b.set_point(0, (0.0, 1.0), 0.05, stop=True)
    assert b.mode[0] == STOP


def test_a_halted_body_neither_moves_nor_avoids():
    b = body()
    b.set_point(0, (1.0, 0.0), 0.05)
    run(b, 0j, 0.0, 5)
    b.halt(0)
    steps, _, _ = run(b, 0j, 0.0, 5, obstacles={1: {0: 0.0}})
    assert [s for s, _ in steps[1:]] == [0, 0, 0, 0] and not b.ready_to_avoid(6)[0]
