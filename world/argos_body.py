"""The argos body (``robot.body = "argos"``): CPFA-ARGoS's BaseController movement.

Where our firmware turns in closed loop and then drives, CPFA-ARGoS moves in timed,
open-loop movements (CPFA-ARGoS source/Base/BaseController.cpp; docs/model.md has each
line): at rest it plans one movement towards its target, a turn if the bearing is off by
more than the angle tolerance, else a drive of the whole distance, and starts it the next
tick; a movement runs its ticks and one more (the wheels keep their speed on the tick it
ends), and the body rests a tick before planning again. A turn of d degrees lasts
ceil(ticks/s x turn_arc x d / wheel speed) ticks, whatever the true turn rate. Every tick,
an obstacle within the avoidance cone drops the plan: the body turns until the obstacle
is at the cone's edge and then drives one search step. A target outside the forage range
is replaced by the body's own position, with a turn of 37.5 degrees to the right. A new
target does not interrupt a movement under way; only the brain's ``stop`` does.

It keeps the firmware's interface (set_point, halt, arrive, ready_to_avoid, steer), so
the world runs either body the same way, in both harnesses.
"""

from __future__ import annotations

import math

import numpy as np

from protocol.scenario import Params

STOP, LEFT, RIGHT, FORWARD = 0, 1, 2, 3
EDGE_TURN_DEG = 37.5  # BaseController::SetTarget's turn at the forage range's edge


class ArgosBody:
    def __init__(self, n: int, params: Params, forage_half: float):  # no randomness: none in BaseController
        p = self.p = params
        r = p.robot
        self.dt = p.world.tick_s
        self.ticks_per_s = round(1 / self.dt)
        self.half = forage_half
        self.wheel_cm_s = 100 * r.turn_rate_rps * r.axle_m / 2  # the wheels' speed in a turn
        self.speed_cm_s = 100 * r.speed_mps
        self.angle_tol = r.turn_tolerance_rad
        self.dist_tol = r.arrival_m  # CPFA-ARGoS's Target/NestDistanceTolerance
        self.cone = r.avoid_cone_deg
        self.step_m = p.search.step_m
        # the brain's set-point and when it counts as reached (the arrival event)
        self.target = np.zeros(n, dtype=np.complex128)
        self.has_target = np.zeros(n, dtype=bool)
        self._tol = np.full(n, r.arrival_m)
        # the body's own plan: where it is going, and the movement under way
        self.goal: list[complex | None] = [None] * n
        self.mode = [STOP] * n
        self.ticks = [0] * n
        self.stack: list[list[tuple[int, float]]] = [[] for _ in range(n)]  # (kind, size): turns in degrees left
        self.wheels = [STOP] * n  # what the wheels are doing; kept until set again
        self.active = np.ones(n, dtype=bool)  # halted bodies neither move nor avoid
        self.avoids = 0  # avoidance manoeuvres begun (BaseController's collision_counter)
        # ARGoS's dynamics2d runs physics_steps steps a tick and a new wheel speed acts from
        # the second: a tick's motion is 1/physics_steps of the last tick's command
        self.lag = 1 / r.physics_steps
        self._last_speed, self._last_turn = np.zeros(n), np.zeros(n)

    # -- the brain's side ------------------------------------------------------
    def set_point(self, i: int, target, tolerance: float, at: complex = 0j, stop: bool = False) -> None:
        self.active[i] = True
        if stop:
            self._stop(i)
        if target is None:  # nothing new to go to: the movement under way goes on
            self.has_target[i] = False
            return
        t = complex(target[0], target[1])
        if abs(t.real) > self.half or abs(t.imag) > self.half:
            t = at
            self._turn(i, -EDGE_TURN_DEG)
        self.goal[i] = t
        self.target[i] = complex(target[0], target[1])
        self.has_target[i] = True
        self._tol[i] = max(tolerance, 1e-3)

    def halt(self, i: int) -> None:
        self.has_target[i] = False
        self.goal[i] = None
        self.stack[i].clear()
        self._stop(i)
        self.wheels[i] = STOP
        self.active[i] = False

    # -- the world's side --------------------------------------------------------
    def arrive(self, z) -> np.ndarray:
        """Mark the bodies that reached their set-point now (the brain's event)."""
        self._z = z
        dist = np.abs(self.target - z)
        arrived = self.has_target & (dist <= self._tol)
        if np.count_nonzero(arrived):
            self.has_target &= ~arrived
        return arrived

    def step(self, tick: int, z, heading, obstacles: dict[int, float]):
        """Return (speed, turn, arrived) for this tick: ``arrive`` then ``steer``."""
        arrived = self.arrive(z)
        return (*self.steer(tick, heading, obstacles), arrived)

    def ready_to_avoid(self, tick: int) -> np.ndarray:
        return self.active  # BaseController::Move checks every tick, moving or not

    def steer(self, tick: int, heading, obstacles: dict[int, float]):
        """(speed, turn) for this tick: BaseController::Move for every body."""
        n = len(self.mode)
        speed, turn = np.zeros(n), np.zeros(n)
        zs, hs = self._z.tolist(), heading.tolist()
        v, w = self.p.robot.speed_mps, self.p.robot.turn_rate_rps
        for i in np.flatnonzero(self.active).tolist():
            b = obstacles.get(i)
            if b is not None:
                self._avoid(i, math.degrees(b))
            mode = self.mode[i]
            if mode == STOP:
                self.wheels[i] = STOP
                self._next_movement(i, zs[i], hs[i])
            else:
                left = self.ticks[i]
                self.ticks[i] = left - 1
                if left <= 0:
                    self._stop(i)  # the wheels keep this tick what they did the last
                else:
                    self.wheels[i] = mode
            wheels = self.wheels[i]
            if wheels == FORWARD:
                speed[i] = v
            elif wheels == LEFT:
                turn[i] = w
            elif wheels == RIGHT:
                turn[i] = -w
        lag = self.lag
        moved = (lag * self._last_speed + (1 - lag) * speed, lag * self._last_turn + (1 - lag) * turn)
        self._last_speed, self._last_turn = speed, turn
        return moved

    # -- BaseController ----------------------------------------------------------
    def _avoid(self, i: int, bearing_deg: float) -> None:
        """CollisionDetection: an obstacle in the cone drops the plan for a turn away and a step."""
        if not -self.cone <= bearing_deg <= self.cone:
            return
        self.avoids += 1
        self._stop(i)
        self.stack[i] = [(FORWARD, self.step_m)]
        if bearing_deg <= 0:
            self._turn(i, self.cone - bearing_deg)
        else:
            self._turn(i, -(self.cone + bearing_deg))

    def _next_movement(self, i: int, z: complex, heading: float) -> None:
        """SetNextMovement: at rest with nothing planned, plan one movement; else start it."""
        stack = self.stack[i]
        if stack:
            kind, size = stack.pop()
            if kind == FORWARD:
                self._forward(i, size)
            elif kind == STOP:
                self._stop(i)
            else:
                self._turn(i, size)
            return
        goal = self.goal[i]
        if goal is None:
            return
        d = goal - z
        dist = abs(d)
        if dist < self.dist_tol:
            stack.append((STOP, 0.0))
            return
        err = math.remainder(heading - math.atan2(d.imag, d.real), 2 * math.pi)
        if abs(err) > self.angle_tol:
            stack.append((LEFT, -math.degrees(err)))  # degrees to the left; < 0: to the right
        else:
            stack.append((FORWARD, dist))

    def _turn(self, i: int, degrees: float) -> None:
        """SetLeftTurn (degrees > 0) or a right turn (< 0), timed by SetTargetAngleDistance."""
        if degrees == 0:
            self._stop(i)
            return
        self.mode[i] = LEFT if degrees > 0 else RIGHT
        self.ticks[i] = math.ceil(self.ticks_per_s * self.p.robot.turn_arc_cm_per_deg * abs(degrees) / self.wheel_cm_s)

    def _forward(self, i: int, metres: float) -> None:
        """SetMoveForward, timed by SetTargetTravelDistance."""
        if metres <= 0:
            self._stop(i)
            return
        self.mode[i] = FORWARD
        self.ticks[i] = math.ceil(self.ticks_per_s * metres * 100.0 / self.speed_cm_s)

    def _stop(self, i: int) -> None:
        self.mode[i] = STOP
        self.ticks[i] = 0
