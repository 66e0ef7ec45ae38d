import math

import numpy as np

from world.sensing import ProximitySensor, count_within, first_within, nearest_within

R, PROX, HALF = 0.08, 0.3, 3.0


def naive(z, heading):
    """Every body against every wall and body, every tick: what the sensor must equal."""
    found = {}
    for i, zi in enumerate(z):
        walls = [
            (HALF - zi.real, HALF, zi.imag),
            (zi.real + HALF, -HALF, zi.imag),
            (HALF - zi.imag, zi.real, HALF),
            (zi.imag + HALF, zi.real, -HALF),
        ]
        gap, ox, oy = min(walls)
        gap -= R
        others = [(abs(zj - zi) - 2 * R, j) for j, zj in enumerate(z) if j != i]
        dj, j = min(others)
        if dj < gap:
            gap, ox, oy = dj, z[j].real, z[j].imag
        if gap <= PROX + 1e-12:
            b = math.atan2(oy - zi.imag, ox - zi.real) - heading[i]
            found[i] = (b + math.pi) % (2 * math.pi) - math.pi
    return found


def walk(seed, n=8, ticks=400, step=0.02):
    """Bodies drifting at random in the arena, several of them crowded at the start."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(-1, 1, n) + 1j * rng.uniform(-1, 1, n)
    heading = rng.uniform(-math.pi, math.pi, n)
    for _ in range(ticks):
        z = z + step * np.exp(1j * heading)
        z = np.clip(z.real, -HALF + R, HALF - R) + 1j * np.clip(z.imag, -HALF + R, HALF - R)
        heading = heading + rng.normal(0, 0.2, n)
        yield z, heading


def test_scheduled_screens_find_what_screening_every_tick_finds():
    hits = 0
    for seed in range(3):
        sensor = ProximitySensor(R, PROX, HALF, 0.02)
        for tick, (z, heading) in enumerate(walk(seed), start=1):
            want = naive(z, heading)
            assert sensor.sense(tick, z, heading) == want
            hits += bool(want)
    assert 100 < hits < 3 * 400  # both crowded and clear ticks were tried


def test_only_the_bodies_that_ask_are_answered_and_the_schedule_does_not_change():
    asked = np.array([True, False] * 4)
    full = ProximitySensor(R, PROX, HALF, 0.02)
    some = ProximitySensor(R, PROX, HALF, 0.02)
    for tick, (z, heading) in enumerate(walk(7), start=1):
        want = {i: b for i, b in full.sense(tick, z, heading).items() if asked[i]}
        assert some.sense(tick, z, heading, asked.copy()) == want
        assert (some.next_screen, some.next_walls) == (full.next_screen, full.next_walls)


def test_nearest_within_reach_and_counts():
    pts = np.array([0.3 + 0j, 0.1 + 0.05j, -0.1 + 0j, 5 + 5j])
    assert nearest_within(0j, pts, 0.12) == 2  # the nearest of the two within reach
    assert nearest_within(0j, pts, 0.05) == -1
    assert count_within(0j, pts, 0.35) == 3


def test_first_within_takes_the_array_order_not_the_nearest():
    pts = np.array([0.3 + 0j, 0.1 + 0.05j, -0.1 + 0j, 5 + 5j])
    assert first_within(0j, pts, 0.12) == 1  # both 1 and 2 are within reach; 1 comes first
    assert first_within(0j, pts, 0.05) == -1


def test_a_find_takes_and_counts_around_what_the_sensing_parameters_name():
    from protocol.scenario import Scenario
    from world.core import World

    # the robot at the origin reaches 0 and 1, 1 the nearer; distances (m):
    #            to robot  to 0   to 1
    # 0 first      0.12     -     0.16
    # 1 nearest    0.10    0.16    -
    # 2            0.28    0.16   0.30
    # 3            0.25    0.35   0.32      (the density radius is 0.283 m)
    layout = np.array([0.12 + 0j, 0.1j, 0.28 + 0j, -0.2 - 0.15j])

    def find(**params):
        sc = Scenario(robots=1, seed=1, overrides=tuple((f"sensing.{k}", v) for k, v in params.items()))
        world = World(sc, np.random.default_rng(0), np.random.default_rng(1))
        world.resources = layout.copy()
        world._sensed = layout.copy()
        world.in_arena = np.ones(len(layout), dtype=bool)
        world.z[0] = 0j
        picked, density = world._try_pickup(0)
        return int(world.carrying[0]), density

    assert find() == (1, 1 + 1)  # the nearest, and around it only 0
    assert find(pick="first") == (0, 1 + 2)  # around 0: 1 and 2
    assert find(density_at="robot") == (1, 1 + 3)  # around the robot: 0, 2 and 3
    assert find(pick="first", density_at="robot") == (0, 1 + 3)  # 1, 2 and 3


def test_the_ring_reads_a_wall_ahead_straight_on_and_ignores_what_its_rays_do_not_reach():
    from world.sensing import RingProximitySensor

    ring = RingProximitySensor(0.085, 0.1, 7.0, 0.01, 6.99)
    z = np.array([6.99 - 0.085 - 0.05 + 0j, -3 + 0j])  # 5 cm from the east face; far from all
    got = ring.sense(1, z, np.array([0.0, 0.0]))
    assert set(got) == {0} and abs(got[0]) < 1e-9
    got = ring.sense(1, z, np.array([math.pi / 2, 0.0]))  # the wall now to the right
    assert math.isclose(got[0], -math.pi / 2, abs_tol=1e-9)


def test_the_ring_bearing_is_the_mean_reading_vector_so_obstacles_either_side_cancel():
    from world.sensing import RingProximitySensor

    ring = RingProximitySensor(0.085, 0.1, 7.0, 0.01, 6.99)
    # bodies 0.2 m away at +-60 degrees: alone, each is seen at its own side; together the
    # readings' mean points straight ahead, as CPFA-ARGoS's avoidance reads it
    left, right = 0.2 * complex(math.cos(1.047), math.sin(1.047)), 0.2 * complex(math.cos(-1.047), math.sin(-1.047))
    one = ring.sense(1, np.array([0j, left]), np.zeros(2))
    assert one[0] > 0.5
    both = ring.sense(1, np.array([0j, left, right]), np.zeros(3))
    assert abs(both.get(0, 0.0)) < 1e-9  # ahead, or no vector at all (exactly cancelled)


def ring_one_body_at_a_time(ring, near, z, heading):
    """The ring's bearings computed body by body and ray by ray: what the sensor must equal."""
    from world.sensing import ring_reading

    r, reach, face = ring.radius, ring.proximity, ring.face
    found = {}
    for i in np.flatnonzero(near):
        t = []
        for a in ring.ray_angles:
            u = complex(math.cos(heading[i] + a), math.sin(heading[i] + a))
            q = z[i] + r * u
            hits = [
                (w - s) / g
                for w, s, g in (
                    (face, q.real, u.real),
                    (-face, q.real, u.real),
                    (face, q.imag, u.imag),
                    (-face, q.imag, u.imag),
                )
                if g * w > 0 and (w - s) / g >= 0
            ]
            for j in range(len(z)):
                f = q - z[j]
                b = (f * u.conjugate()).real
                c = abs(f) ** 2 - r * r
                if j != i and abs(z[j] - z[i]) <= 2 * r + reach and b * b - c >= 0:
                    hit = 0.0 if c <= 0 else -b - math.sqrt(b * b - c)
                    hits += [hit] if hit >= 0 else []
            t.append(min(hits, default=math.inf))
        v = sum(
            float(ring_reading(d)) * complex(math.cos(a), math.sin(a)) for d, a in zip(t, ring.ray_angles) if d <= reach
        )
        if v != 0:
            found[int(i)] = math.atan2(v.imag, v.real)
    return found


def test_the_ring_equals_its_body_by_body_reading_in_crowds_and_at_walls():
    from world.sensing import RingProximitySensor

    rng = np.random.default_rng(5)
    ring = RingProximitySensor(0.085, 0.1, 1.0, 0.01, 0.99)
    checked = 0
    for _ in range(40):
        z = rng.uniform(-0.95, 0.95, 12) + 1j * rng.uniform(-0.95, 0.95, 12)
        heading = rng.uniform(-math.pi, math.pi, 12)
        near = np.ones(12, dtype=bool)
        got, want = ring._bearings(near, z, heading, None), ring_one_body_at_a_time(ring, near, z, heading)
        assert got.keys() == want.keys()
        assert all(math.isclose(got[i], want[i], abs_tol=1e-9) for i in got)
        checked += len(got)
    assert checked > 100  # most bodies in these crowds see something


def test_the_compiled_screens_give_numpy_s_distances_bit_for_bit_ties_included():
    """The kernels stand in for numpy's arrays (world/kernels.py): the same nearest body,
    the lowest index of equals as argmin gives, and the same distance, to the last bit."""
    from world import kernels

    rng = np.random.default_rng(5)
    for n in (2, 3, 16, 64, 300):
        z = rng.uniform(-20, 20, n) + 1j * rng.uniform(-20, 20, n)
        z[: n // 3] = np.round(z[: n // 3])  # a lattice: equal distances, equal x
        z[-1] = z[0]  # two bodies on one spot
        d = np.abs(z[None, :] - z[:, None])
        d.flat[:: n + 1] = np.inf
        want_js = d.argmin(axis=1)
        want = d[np.arange(n), want_js]
        js, nearest, near = np.empty(n, dtype=np.int64), np.empty(n), np.empty(n, dtype=bool)
        order = rng.permutation(n)  # any order it was left in
        count, least = kernels.nearest_pairs(z, 1.0, order, js, nearest, near)
        assert (np.diff(z.real[order]) >= 0).all()
        assert (js == want_js).all() and (nearest == want).all() and least == want.min()
        assert (near == (want <= 1.0)).all() and count == int((want <= 1.0).sum())
        flat = np.abs(z)
        got = np.array([kernels.cabs(c.real, c.imag) for c in z.tolist()])
        assert (got == flat).all()
        for r in (0.0, 1.5, 4.0):  # the gripper's searches, as numpy's argmin and masks gave them
            c = complex(z[1])
            d = np.abs(z - c)
            k = int(d.argmin())
            assert nearest_within(c, z, r) == (k if d[k] <= r else -1)
            hits = np.flatnonzero(d <= r)
            assert first_within(c, z, r) == (int(hits[0]) if len(hits) else -1)
            assert count_within(c, z, r) == len(hits)
