"""The tick's per-body loops, compiled (numba): one pass over the bodies where numpy took a
dozen array operations, each with its own call.

Every function computes what the numpy expressions it replaced computed, operation for
operation and in the same order, so a record made with them equals one made before,
bit for bit (the behaviour records in tests/data say so). Two of those operations are
numpy's own and are written here as numpy computes them:

* ``cabs``, numpy's complex absolute value: not libm's ``hypot`` but the larger part
  times sqrt(1 + r^2), with r the ratio of the smaller to the larger and 1 + r^2 one
  fused multiply-add (numpy/_core/src/umath/loops_unary_complex.dispatch.cpp, OpCabs,
  lines 23-49);
* a real array times a complex one: the real operand made complex first, so its
  product with c + is is (x c - 0 s) + i (x s + 0 c).

Angles are libm's (``math.atan2``, ``math.cos``, ``math.sin``), as the numpy code's were.
Compiled once and cached beside this file (``cache=True``), so a process pays the
compilation only the first time.

One module of a little over 300 lines: every kernel rests on ``cabs`` and the sensor's
compose one another (``sense`` is ``near_walls``, ``nearest_pairs`` and ``bearings``), so
the rules that keep the records equal are read in one place.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

TWO_PI = 2 * math.pi


@intrinsic
def _fma(typingctx, a, b, c):
    """a * b + c rounded once (LLVM's fma: the instruction where the CPU has one)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@njit(cache=True, inline="always")
def cabs(re: float, im: float) -> float:
    """|re + i im| as numpy's ``np.abs`` gives it for a complex array."""
    re, im = abs(re), abs(im)
    if math.isinf(re) or math.isinf(im):
        return math.inf
    if math.isnan(re) or math.isnan(im):
        return math.nan
    larger = re if re > im else im
    smaller = im if im < re else re
    ratio = 0.0 if larger == 0.0 or math.isinf(smaller) else smaller / larger
    return math.sqrt(_fma(ratio, ratio, 1.0)) * larger


@njit(cache=True)
def arrive(target, z, has_target, tol, dz, dist, arrived) -> int:
    """Each body's offset to its set-point and its length (into ``dz`` and ``dist``);
    the bodies within their tolerance of it arrive (``arrived``) and lose it. Returns
    how many arrived."""
    count = 0
    for i in range(len(z)):
        d = target[i] - z[i]
        dz[i] = d
        dist[i] = cabs(d.real, d.imag)
        arrived[i] = has_target[i] and dist[i] <= tol[i]
        if arrived[i]:
            has_target[i] = False
            count += 1
    return count


@njit(cache=True)
def ready(has_target, avoid_until, tick, out):
    """The bodies a newly sensed obstacle can set off (moving, not already avoiding)."""
    for i in range(len(has_target)):
        out[i] = has_target[i] and avoid_until[i] < tick
    return out


@njit(cache=True)
def steer(
    dz, dist, heading, moving, avoid_until, avoid_heading, tick, any_avoiding, dt, top, rate, aligned, speed, turn
):
    """(speed, turn) of every body, into ``speed`` and ``turn``: towards its set-point, or
    along its avoidance heading while a manoeuvre lasts (``any_avoiding``: one may);
    turning at most ``rate``, driving only when within ``aligned`` of the heading wanted
    and never past the set-point within one tick."""
    per_tick = 1 / dt
    for i in range(len(dz)):
        if any_avoiding and avoid_until[i] >= tick:
            desired, v = avoid_heading[i], top
        else:
            desired, v = math.atan2(dz[i].imag, dz[i].real), dist[i] * per_tick
        err = desired - heading[i]
        err += math.pi
        err %= TWO_PI
        err -= math.pi
        t = err * per_tick
        t = rate if t > rate else t  # np.minimum and np.maximum: a NaN stays a NaN
        t = -rate if t < -rate else t
        turn[i] = t * (1.0 if moving[i] else 0.0)
        v = top if v > top else v
        speed[i] = v * (1.0 if moving[i] and abs(err) <= aligned else 0.0)


@njit(cache=True)
def move(speed, heading, turn, dt, velocity, turned) -> None:
    """Each body's velocity (``speed`` along ``heading``) and its heading after ``turn``
    for dt, wrapped to [-pi, pi)."""
    for i in range(len(speed)):
        h, s = heading[i], speed[i]
        c, n = math.cos(h), math.sin(h)
        velocity[i] = complex(s * c - 0.0 * n, s * n + 0.0 * c)
        a = h + turn[i] * dt
        a += math.pi
        a %= TWO_PI
        a -= math.pi
        turned[i] = a


@njit(cache=True)
def moved(
    z, z0, distance, nest_radius, was_in, in_nest, nest_visits, arrived, arrived_since, carried, dropping, events
) -> int:
    """After the physics: each body's distance driven, whether it stands in the nest and
    entered it now (a nest visit), whether it drops a load there (``dropping``) and its
    events (arrived, entered or dropping); ``arrived_since`` keeps an arrival until the
    brain is told. Returns how many drop a load."""
    drops = 0
    for i in range(len(z)):
        d = z[i] - z0[i]
        distance[i] += cabs(d.real, d.imag)
        in_nest[i] = cabs(z[i].real, z[i].imag) <= nest_radius
        came = in_nest[i] and not was_in[i]
        if came:
            nest_visits[i] += 1
        if arrived[i]:
            arrived_since[i] = True
        dropping[i] = in_nest[i] and carried[i]
        drops += dropping[i]
        events[i] = arrived[i] or came or dropping[i]
    return drops


@njit(cache=True)
def due(wake_tick, tick, events, alive):
    """The bodies whose brains are woken now, in id order: their wake tick has come, or
    a live one had an event."""
    out = np.empty(len(wake_tick), dtype=np.int64)
    k = 0
    for i in range(len(wake_tick)):
        if wake_tick[i] <= tick or (events[i] and alive[i]):
            out[k] = i
            k += 1
    return out[:k]


@njit(cache=True)
def sort_by_x(z, order) -> None:
    """``order`` (a permutation of the bodies, kept from the last call) put in order of x
    by insertion: bodies move little in a tick, so it is nearly sorted already."""
    for k in range(1, len(order)):
        i = order[k]
        x = z[i].real
        m = k - 1
        while m >= 0 and z[order[m]].real > x:
            order[m + 1] = order[m]
            m -= 1
        order[m + 1] = i


@njit(cache=True)
def nearest_pairs(z, reach, order, js, nearest, near) -> tuple:
    """Each body's nearest other body (of equals, the lowest index, as argmin over a row of
    the distance matrix), its distance, and whether that is within ``reach``; returns (how
    many are, the least distance).

    Exact without the matrix: the bodies taken in order of x (``order``, sorted here),
    each one's search stops on either side at the first body whose x alone is farther
    than the nearest found, and passes over one whose y alone is (a distance is never
    less than either part: ``cabs`` is the larger part times a factor of at least 1).
    The order equal x's come in changes nothing: ties go to the lowest index."""
    n = len(z)
    sort_by_x(z, order)
    count, least = 0, math.inf
    for k in range(n):
        i = order[k]
        best, at = math.inf, n
        for step in (1, -1):
            m = k + step
            while 0 <= m < n:
                j = order[m]
                m += step
                d = z[j] - z[i]
                if abs(d.real) > best:
                    break
                if abs(d.imag) > best:
                    continue
                dj = cabs(d.real, d.imag)
                if dj < best or (dj == best and j < at):
                    best, at = dj, j
        js[i], nearest[i] = at, best
        near[i] = best <= reach
        count += near[i]
        least = best if best < least else least
    return count, least


@njit(cache=True)
def near_walls(z, half, obstacle_gap, reach, near) -> tuple:
    """Which bodies' centres lie within ``reach`` of a wall of the square of half-side
    ``half``, or of an obstacle (``obstacle_gap``, each centre's gap to the nearest; empty:
    there are none), into ``near``; returns (how many, the least gap of any centre)."""
    count, least = 0, math.inf
    obstacles = len(obstacle_gap) > 0
    for i in range(len(z)):
        ax, ay = abs(z[i].real), abs(z[i].imag)
        gap = half - (ax if ax >= ay or math.isnan(ax) else ay)  # np.maximum: a NaN wins
        if obstacles:
            og = obstacle_gap[i]
            gap = og if og < gap or math.isnan(og) else gap  # np.minimum
        near[i] = gap <= reach
        count += near[i]
        least = gap if gap < least else least
    return count, least


@njit(cache=True)
def bearings(near, z, heading, with_pairs, js, dmin, obstacle, radius, proximity, half, found, bearing) -> int:
    """The bearing, relative to its heading, of the nearest wall, obstacle or body of each
    body in ``near`` that has one within ``proximity`` of its surface (its index into
    ``found``, the bearing into ``bearing``, in body order); returns how many.

    ``obstacle``: each near body's nearest obstacle point as (gap, x, y) rows (empty: no
    obstacles); ``js`` and ``dmin`` each body's nearest body and its distance, when
    ``with_pairs``. A wall's point is the one square to its face; of two at one gap, the
    smaller (x, y) first, as Python's ``min`` of (gap, x, y) tuples orders them."""
    k = 0
    for i in range(len(z)):
        if not near[i]:
            continue
        xi, yi = z[i].real, z[i].imag
        gap, ox, oy = half - xi, half, yi
        for g, wx, wy in ((xi + half, -half, yi), (half - yi, xi, half), (yi + half, xi, -half)):
            if g < gap or (g == gap and (wx < ox or (wx == ox and wy < oy))):
                gap, ox, oy = g, wx, wy
        if len(obstacle) and obstacle[i, 0] < gap:
            gap, ox, oy = obstacle[i, 0], obstacle[i, 1], obstacle[i, 2]
        gap -= radius
        if with_pairs:
            dj = dmin[i] - 2 * radius
            if dj < gap:
                j = js[i]
                gap, ox, oy = dj, z[j].real, z[j].imag
        if gap <= proximity + 1e-12:
            b = math.atan2(oy - yi, ox - xi) - heading[i]
            found[k] = i
            bearing[k] = (b + math.pi) % TWO_PI - math.pi
            k += 1
    return k


@njit(cache=True)
def nearest_within(z, points, r) -> int:
    """The index of the nearest point (the first of equals) if it lies within r of z, or -1.
    A point whose larger coordinate offset alone is no nearer than the nearest so far is
    passed over without its distance: ``cabs`` is never less than that offset."""
    best, at = math.inf, -1
    for k in range(len(points)):
        d = points[k] - z
        ax, ay = abs(d.real), abs(d.imag)
        if at >= 0 and (ax >= best or ay >= best):
            continue
        dk = cabs(d.real, d.imag)
        if dk < best or at < 0:
            best, at = dk, k
    return at if at >= 0 and best <= r else -1


@njit(cache=True)
def first_within(z, points, r) -> int:
    """The index of the first point, in the array's order, within r of z, or -1."""
    for k in range(len(points)):
        d = points[k] - z
        if abs(d.real) <= r and abs(d.imag) <= r and cabs(d.real, d.imag) <= r:
            return k
    return -1


@njit(cache=True)
def count_within(z, points, r) -> int:
    """How many points lie within r of z."""
    count = 0
    for k in range(len(points)):
        d = points[k] - z
        if abs(d.real) <= r and abs(d.imag) <= r:
            count += cabs(d.real, d.imag) <= r
    return count


@njit(cache=True)
def sense(tick, z, heading, asking, schedule, radius, proximity, half, max_closing, work, order, found, bearing) -> int:
    """The nearest-obstacle sensor's tick in an arena without obstacles, in one call: the
    walls' screen, the pairs' screen when it is due, and the bearings of the bodies in
    ``asking`` that have something within range (into ``found`` and ``bearing``; returns
    how many). ``schedule`` holds the ticks the two screens are next due at, moved on as
    world.sensing.ProximitySensor describes; ``work`` is (near, pair_near, js, dmin) and
    ``order`` the bodies' order of x, kept from call to call."""
    if tick < schedule[0] and tick < schedule[1]:
        return 0
    near, pair_near, js, dmin = work
    n = len(z)
    count, least = near_walls(z, half, np.empty(0), radius + proximity, near)
    if not count:
        schedule[0] = tick + max(1, int((least - radius - proximity) / max_closing))
    with_pairs = n > 1 and tick >= schedule[1]
    if with_pairs:
        count, least = nearest_pairs(z, 2 * radius + proximity, order, js, dmin, pair_near)
        if count:
            schedule[1] = tick + 1
        else:
            schedule[1] = tick + max(1, int((least - 2 * radius - proximity) / (2 * max_closing)))
    any_near = False
    for i in range(n):
        near[i] = (near[i] or (with_pairs and pair_near[i])) and asking[i]
        any_near = any_near or near[i]
    if not any_near:
        return 0
    return bearings(near, z, heading, with_pairs, js, dmin, np.empty((0, 3)), radius, proximity, half, found, bearing)
