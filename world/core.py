"""The world: the only owner of ground truth (bodies, resources, the clock).

``step()`` advances one tick: every body's firmware runs, pymunk moves the
bodies, deliveries happen in the nest, and the brains that asked to be woken
(or had an event) get an Observation. ``command()`` hands a brain's answer
to its body. Commands apply in robot-id order, so nothing depends on the
order in which answers arrive.

Long because the tick's physical order is one class's: the physics, sensing,
firmware and trails it calls live in modules of their own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from protocol.exchange import FaultSchedule
from protocol.geometry import GridGeometry
from protocol.links import LinkLayer
from protocol.messages import Command, NestTruth, Observation
from protocol.obstacles import Obstacles
from protocol.scenario import Scenario, layout_points
from protocol.seeds import LAYOUT, streams
from world import cpfa_argos_layouts, distributions, hooks, kernels, sensing
from world.argos_body import ArgosBody
from world.firmware import Firmware
from world.hooks import Hooked, HookFault
from world.physics import WALL_RADIUS_M, Physics
from world.respawn import Respawn
from world.series import Sampler
from world.time_use import TimeUse
from world.trails import Trails

NEVER = 2**62
NO_WALLS_M = 1e6  # world.walls off: the walls stand so far out that nothing meets them
FAR = sensing.FAR
DROP_AHEAD_M = 0.15  # a dead body's load lands this far ahead of its centre (decided)


@dataclass
class Tally:
    """Per-run counters and ground-truth history the record is built from."""

    delivery_ticks: list[int] = field(default_factory=list)
    delivery_robots: list[int] = field(default_factory=list)  # who made each delivery
    delivery_boots: list[int] = field(default_factory=list)  # ... in which of its boots (0: the first)
    delivery_from: list[complex] = field(default_factory=list)  # ... of the resource that lay where
    pickup_ticks: list[int] = field(default_factory=list)
    wakes: int = 0
    drops: int = 0  # resources dropped by a dead body


def start_lattice(n: int, spacing: float) -> np.ndarray:
    """A square lattice of n points centred on the nest (row by row)."""
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    pts = [((c - (cols - 1) / 2) * spacing, (r - (rows - 1) / 2) * spacing) for r in range(rows) for c in range(cols)]
    return np.array(pts[:n])


def place_resources(scenario: Scenario, layout_rng: np.random.Generator) -> np.ndarray:
    """The resources' positions (an N x 2 array, metres): the world's layout for this
    stream, and any other simulator's that is to be compared on the same layout; or the
    layout the scenario replays (``world.layout``)."""
    w = scenario.params.world
    if w.layout:
        return np.array(layout_points(w.layout), dtype=float)
    half = scenario.arena_m / 2 - w.forage_margin_m
    if w.placement == "cpfa_argos":
        return cpfa_argos_layouts.place(scenario.distribution, scenario.resources, half, w.nest_radius_m, layout_rng)
    return distributions.place(scenario.distribution, scenario.resources, half, layout_rng, placement_rule(scenario))


def placement_rule(scenario: Scenario):
    """What a place must be clear of beyond the nest and the other resources: the
    obstacles and what lies outside the boundary, if there are any (None: nothing more)."""
    return _clear_of(scenario.shapes) if scenario.shapes else None


def _clear_of(obstacles: Obstacles):
    """Placement's rule for a world with obstacles: resources lie outside them, as far from
    their faces as from each other."""

    def free(points: np.ndarray) -> bool:
        return bool(obstacles.clear(points[:, 0] + 1j * points[:, 1], distributions.MIN_SPACING_M).all())

    return free


def check_placement(scenario: Scenario) -> None:
    """Place the scenario's resources as its world will, so that a layout that cannot be
    made (distributions.PlacementError, one line) is said before any process starts."""
    place_resources(scenario, streams(scenario)[LAYOUT])


def wall_side(scenario: Scenario) -> float:
    """The side of the square the walls make; with ``world.walls`` off, a side so large that
    nothing meets it (bodies stay in as their targets do, inside the forage range)."""
    p = scenario.params.world
    return scenario.arena_m - 2 * p.wall_inset_m if p.walls else NO_WALLS_M


class World:
    def __init__(
        self,
        scenario: Scenario,
        layout_rng: np.random.Generator,
        world_rng: np.random.Generator,
        links: LinkLayer | None = None,
    ):
        self.scenario = scenario
        p = self.p = scenario.params
        self.n = scenario.robots
        self.half = scenario.arena_m / 2
        self.forage_half = self.half - p.world.forage_margin_m
        placed = place_resources(scenario, layout_rng)
        self.resources = placed[:, 0] + 1j * placed[:, 1]  # complex positions
        self._layout = self.resources.copy()  # as placed (a dead body's drop moves one)
        self.in_arena = np.ones(len(self.resources), dtype=bool)
        # where the gripper looks: a resource out of the arena moves far away, so the
        # nearest-resource search needs no mask
        self._sensed = self.resources.copy()
        starts = start_lattice(self.n, p.robot.start_spacing_m)
        walls = wall_side(scenario)
        self.obstacles = scenario.shapes  # and the boundary
        self.physics = Physics(walls, p.robot.radius_m, starts, scenario.shapes.walls)
        self.z = self.physics.read()
        self.heading = np.zeros(self.n)  # start heading 0 (docs/model.md)
        if p.robot.body == "argos":
            self.firmware = ArgosBody(self.n, p, self.forage_half)
        else:
            self.firmware = Firmware(self.n, p, world_rng)
        step_m = p.robot.speed_mps * p.world.tick_s
        if p.sensing.proximity == "ring":
            self.proximity = sensing.RingProximitySensor(
                p.robot.radius_m, p.sensing.proximity_m, walls / 2, step_m, walls / 2 - WALL_RADIUS_M, self.obstacles
            )
        else:
            self.proximity = sensing.ProximitySensor(
                p.robot.radius_m, p.sensing.proximity_m, walls / 2, step_m, self.obstacles
            )
        self.tick = 0
        self.carrying = np.full(self.n, -1, dtype=np.int64)  # resource index, -1 = none
        self.carried = np.zeros(self.n, dtype=bool)
        self.alive = np.ones(self.n, dtype=bool)
        self.wake_tick = np.zeros(self.n, dtype=np.int64)
        self.sense = np.zeros(self.n, dtype=bool)
        self.states = [""] * self.n
        self.in_nest = self._in_nest()
        self.nest_visits = np.zeros(self.n, dtype=np.int64)  # entries into the nest since time 0
        self.trails = Trails(GridGeometry(scenario.arena_m, scenario.cell_m), self.z)
        self.distance = np.zeros(self.n)
        self._arrived = np.zeros(self.n, dtype=bool)
        self._delivered = np.zeros(self.n, dtype=bool)
        self.left_start = np.zeros(self.n, dtype=bool)  # has had a set-point since time 0
        self.boots = np.zeros(self.n, dtype=np.int64)  # each body's brain: 0, then one more each restart
        self.picked_from = np.zeros(self.n, dtype=complex)  # where the resource carried lay
        self.tally = Tally()
        self.respawn = (
            None if p.world.respawn == "none" else Respawn(scenario, self.forage_half, placement_rule(scenario))
        )
        # the link layer's observations and commands in flight: (due tick, robot, message)
        self.links = links if links is not None and (links.active("observations") or links.active("commands")) else None
        self.late_wakes: list[tuple[int, int, Observation]] = []
        self.late_cmds: list[tuple[int, int, Command]] = []
        self.ended_by: str | None = None  # a world hook ended the trial, or failed
        self.world_fault: dict | None = None
        self.free_slots: list[int] = []  # slots a hook may fill: delivered with nothing to bring them back, or removed
        self.added = self.removed = self.adds_refused = 0  # a hook's resources
        w = p.world
        outage = FaultSchedule.of(scenario) if p.faults.server_down_s > 0 else None
        self.sampler = Sampler(w.sample_s, w.tick_s, self.trails.grid.n**2, outage) if w.sample_s > 0 else None
        self.time_use = TimeUse(self.half, self.forage_half, w.tick_s) if w.time_use else None
        self.hook = None
        if w.hook:
            try:
                self.hook = Hooked(scenario)
            except HookFault as fault:
                self._hook_failed(fault)
        self._hook_and_sample("start")

    # -- ground truth -------------------------------------------------------
    @property
    def delivered(self) -> int:
        return len(self.tally.delivery_ticks)

    @property
    def done(self) -> bool:
        """Every resource delivered (never, when they come back: such a trial runs its time
        or until its hook ends it), or the world hook ended the trial."""
        if self.ended_by is not None:
            return True
        if self.respawn is not None:
            return False
        if self.hook is None:
            return self.delivered == len(self.resources)
        return not (self.in_arena.any() or self.carried.any())  # a hook's may have come and gone

    def oracle_s(self) -> float:
        """The oracle lower bound for this layout (world.oracle)."""
        from world.oracle import oracle_lower_bound

        p = self.p
        return oracle_lower_bound(self._layout, self.n, p.robot.speed_mps, p.world.nest_radius_m, p.sensing.reach_m)

    def outcome(self) -> dict:
        """What a run record takes from the world (protocol.record.build_record)."""
        return {
            "delivery_ticks": self.tally.delivery_ticks,
            "delivery_robots": self.tally.delivery_robots,
            "delivery_boots": self.tally.delivery_boots,
            "delivery_from": self.tally.delivery_from,
            "pickup_ticks": self.tally.pickup_ticks,
            "distance_m": float(self.distance.sum()),
            "sim_steps": self.tick,
            "oracle_s": self.oracle_s(),
            **({} if self.respawn is None else {"respawn": self._respawn_outcome()}),
            **self._world_outcome(),
        }

    def _world_outcome(self) -> dict:
        """What a record holds of the hook, the measures over time and the time use
        (nothing without them)."""
        out: dict = {}
        if self.scenario.params.world.hook:
            world = hooks.check(self.scenario).record_fields(self.scenario)
            world.update(ended_by=self.ended_by, world_fault=self.world_fault, hook_added=self.added)
            world.update(hook_removed=self.removed, hook_adds_refused=self.adds_refused)
            world["hook_measures"] = dict(self.hook.measures) if self.hook is not None else {}
            out["world"] = world
        if self.sampler is not None:
            self.sampler.last(self, self.hook.measures if self.hook is not None else {})
            out.setdefault("world", {})["series"] = self.sampler.rows
        if self.time_use is not None:
            out.setdefault("world", {})["time_use"] = self.time_use.counters(getattr(self.firmware, "avoids", None))
        return out

    def _respawn_outcome(self) -> dict:
        r = self.respawn
        return {"came_back": r.came_back, "dropped": r.dropped, "waiting": r.pending()}

    def resources_conserved(self) -> bool:
        """delivered or removed (and not back) + in the arena + carried == total, at this tick."""
        carried = int(np.count_nonzero(self.carried))
        back = (self.respawn.came_back if self.respawn is not None else 0) + self.added
        gone = self.delivered + self.removed - back
        return gone + int(self.in_arena.sum()) + carried == len(self.resources)

    def _in_nest(self) -> np.ndarray:
        return np.abs(self.z) <= self.p.world.nest_radius_m

    def counts_as_nest(self, rid: int) -> bool:
        """For the server: in the nest, or still on its start lattice point (every robot
        makes its first nest decision where it starts, docs/model.md)."""
        return bool(self.in_nest[rid]) or not self.left_start[rid]

    def can_upload(self, rid: int) -> bool:
        """The server serves a robot that counts as in the nest and is alive."""
        return self.counts_as_nest(rid) and bool(self.alive[rid])

    def nest_truth(self, rid: int, cells: tuple[int, ...] = ()) -> NestTruth:
        """The facts the server checks a request of ``rid``'s against, now: whether it may
        be served, which nest visit this is, and when its body last stood in ``cells``."""
        passed = dict(zip(cells, self.trails.last_in(rid, cells)))
        return NestTruth(self.can_upload(rid), int(self.nest_visits[rid]), self.tick, passed)

    # -- the tick -----------------------------------------------------------
    def observe_all(self) -> dict[int, Observation]:
        """Time 0: wake the live brains whose first nest decision is now; the others at
        their own start tick (spread gates: robot i at tick i mod start_ticks), rather
        than all at once only to be told to wait."""
        first = np.arange(self.n) % self.scenario.start_ticks
        self.wake_tick[:] = first
        return {i: self._observe(i) for i in range(self.n) if self.alive[i] and first[i] == 0}

    def step(self) -> dict[int, Observation]:
        p = self.p
        dt = p.world.tick_s
        self.tick += 1
        if self.late_cmds:
            self._apply_late_cmds()
        fw = self.firmware
        arrived = fw.arrive(self.z)
        # only a body that can react to an obstacle asks about one: the same answer, cheaper
        near = self.proximity.sense(self.tick, self.z, self.heading, fw.ready_to_avoid(self.tick))
        speed, turn = fw.steer(self.tick, self.heading, near)
        z0, n = self.z, self.n
        velocity, heading = np.empty(n, dtype=np.complex128), np.empty(n)  # new arrays: observations hold no views
        kernels.move(speed, self.heading, turn, dt, velocity, heading)
        self.z = self.physics.step(velocity, dt)
        self.heading = heading
        self.trails.update(self.tick, self.z)
        if self.time_use is not None:
            self.time_use.sample(self.tick, self.z, self.alive, self.states)
        was_in, self.in_nest = self.in_nest, np.empty(n, dtype=bool)
        dropping, events = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
        drops = kernels.moved(
            self.z, z0, self.distance, p.world.nest_radius_m, was_in, self.in_nest, self.nest_visits, arrived,
            self._arrived, self.carried, dropping, events,
        )  # fmt: skip
        if drops:
            self._deliver(dropping.nonzero()[0])
        if self.respawn is not None:
            self._come_back()
        if self.hook is not None or self.sampler is not None:
            self._hook_and_sample("tick")
        due = kernels.due(self.wake_tick, self.tick, events, self.alive)
        if self.links is None or not (self.late_wakes or self.links.active("observations")):
            # no wake can be lost or late: each is observed now, in id order (as through the links)
            return {i: self._observe(i) for i in due.tolist()}
        return self._through_links(due)

    def _deliver(self, robots) -> None:
        """What the robots standing in the nest carried is delivered, in robot-id order."""
        for i in robots:
            if self.respawn is not None:
                self.respawn.delivered(self.tick, int(self.carrying[i]))
            elif self.hook is not None:
                self.free_slots.append(int(self.carrying[i]))
            self.carrying[i] = -1
            self.carried[i] = False
            self.tally.delivery_ticks.append(self.tick)
            self.tally.delivery_robots.append(int(i))
            self.tally.delivery_boots.append(int(self.boots[i]))
            self.tally.delivery_from.append(complex(self.picked_from[i]))
            self._delivered[i] = True

    # -- the world hook and the measures over time ----------------------------------
    def _hook_and_sample(self, what: str) -> None:
        if self.hook is not None and self.ended_by is None:
            try:
                self.hook.run(what, self)
            except HookFault as fault:
                self._hook_failed(fault)
        if self.sampler is not None and self.sampler.due(self.tick):
            self.sampler.sample(self, self.hook.measures if self.hook is not None else {})

    def _hook_failed(self, fault: HookFault) -> None:
        self.world_fault = fault.as_row()
        self.ended_by = str(fault)

    def _come_back(self) -> None:
        """Resources back in the arena this tick (world.respawn)."""
        for k, place in self.respawn.back(self.tick, self._layout, self.resources[self.in_arena]):
            self.resources[k] = self._sensed[k] = place
            self.in_arena[k] = True

    def _through_links(self, due) -> dict[int, Observation]:
        """Wakes through the link layer: a lost one is retried next tick (the body keeps its
        set-point and events), a late one is observed now and delivered later."""
        out = {}
        for i in map(int, due):
            delay = self.links.decide("observations", i)
            if delay is None:
                self.wake_tick[i] = self.tick + 1
            elif delay == 0:
                out[i] = self._observe(i)
            else:
                self.late_wakes.append((self.tick + delay, i, self._observe(i)))
                self.wake_tick[i] = NEVER  # it answers when the wake has reached it
        if self.late_wakes:
            for item in [w for w in self.late_wakes if w[0] <= self.tick]:
                self.late_wakes.remove(item)
                if self.alive[item[1]]:
                    out[item[1]] = item[2]
        return dict(sorted(out.items()))

    def _apply_late_cmds(self) -> None:
        ready = sorted((w for w in self.late_cmds if w[0] <= self.tick), key=lambda w: w[1])
        for item in ready:
            self.late_cmds.remove(item)
            self._apply(item[1], item[2])

    def _observe(self, i: int) -> Observation:
        picked, density = False, 0
        carried = self.carried.item(i)  # .item: the Python value, without a numpy scalar on the way
        if not carried and self.sense.item(i):
            picked, density = self._try_pickup(i)
            carried = picked
        zi = self.z.item(i)
        # in the fields' order, not by keyword: twice as fast, and this runs at every wake
        obs = Observation(
            i,
            self.tick,
            zi.real,
            zi.imag,
            self.heading.item(i),
            self.in_nest.item(i),
            carried,
            self._arrived.item(i),
            picked,
            density,
            self._delivered.item(i),
        )
        self._arrived[i] = False
        self._delivered[i] = False
        self.tally.wakes += 1
        return obs

    def _try_pickup(self, i: int) -> tuple[bool, int]:
        s = self.p.sensing
        zi = self.z.item(i)
        find = sensing.first_within if s.pick == "first" else sensing.nearest_within
        k = find(zi, self._sensed, s.reach_m)
        if k < 0:
            return False, 0
        self.in_arena[k] = False
        self._sensed[k] = FAR
        self.carrying[i] = k
        self.carried[i] = True
        self.picked_from[i] = self.resources[k]
        self.tally.pickup_ticks.append(self.tick)
        if self.time_use is not None:
            self.time_use.picked(self.states[i])
        centre = zi if s.density_at == "robot" else complex(self.resources[k])
        return True, 1 + sensing.count_within(centre, self._sensed, s.density_radius_m)

    def command(self, rid: int, cmd: Command) -> None:
        """Apply a brain's answer to its body (call in robot-id order)."""
        if not self.alive.item(rid):
            return
        if self.links is not None and self.links.active("commands"):
            delay = self.links.decide("commands", rid)
            if delay is None:  # lost: the body keeps its set-point; the brain is woken again
                self.wake_tick[rid] = self.tick + 1
                return
            if delay:
                self.late_cmds.append((self.tick + delay, rid, cmd))
                self.wake_tick[rid] = NEVER
                return
        self._apply(rid, cmd)

    def _apply(self, rid: int, cmd: Command) -> None:
        if not self.alive.item(rid):
            return
        self.firmware.set_point(rid, cmd.target, cmd.tolerance_m, self.z.item(rid), cmd.stop)
        if cmd.target is not None:
            self.left_start[rid] = True
        self.wake_tick[rid] = max(cmd.wake_tick, self.tick + 1)
        self.sense[rid] = cmd.sense
        if self.time_use is not None:
            self.time_use.phase(self.states[rid], cmd.state)
        self.states[rid] = cmd.state

    # -- faults ---------------------------------------------------------------
    def kill(self, rid: int) -> None:
        """A dead brain: the body stops where it stands and drops what it carries there."""
        if not self.alive[rid]:
            return
        self.alive[rid] = False
        self.wake_tick[rid] = NEVER
        self.late_wakes = [w for w in self.late_wakes if w[1] != rid]
        self.late_cmds = [w for w in self.late_cmds if w[1] != rid]
        self.firmware.halt(rid)
        k = self.carrying[rid]
        if k >= 0:
            # dropped just in front of the body, not under it: a dead body is an obstacle,
            # and a resource beneath it could never be reached again
            z = self.z[rid] + DROP_AHEAD_M * np.exp(1j * self.heading[rid])
            h = self.forage_half
            z = complex(min(max(z.real, -h), h), min(max(z.imag, -h), h))
            self.resources[k] = self._sensed[k] = z
            self.in_arena[k] = True
            self.carrying[rid] = -1
            self.carried[rid] = False
            self.tally.drops += 1
        self.states[rid] = "dead"

    def revive(self, rid: int) -> None:
        """A restarted brain takes the same body over; it is woken at the next tick."""
        self.alive[rid] = True
        self.boots[rid] += 1
        self.trails.forget(rid)
        self.wake_tick[rid] = self.tick + 1
        self.sense[rid] = False
        self.states[rid] = "rebooting"

    def await_answer(self, rid: int) -> None:
        """A brain was woken over a network: not woken again until it answers."""
        self.wake_tick[rid] = NEVER

    def rewake(self, rid: int) -> None:
        """A brain whose wake went unanswered for long: woken again at the next tick."""
        self.wake_tick[rid] = self.tick + 1

    def stall(self, rid: int) -> None:
        """A brain that did not answer in time: its body coasts to a stop, senses nothing
        and is not woken again until it answers."""
        self.firmware.halt(rid)
        self.sense[rid] = False
        self.wake_tick[rid] = NEVER
