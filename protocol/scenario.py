"""The scenario: one schema for every harness, with the paper's defaults.

A scenario is the arena, the swarm, the resources, the algorithm and its
parameters. Parameters are grouped (``search.arrival_m``); every one has the
paper's or the reference implementation's value as default, and a preset
(``paper`` | ``canonical``) swaps in another named set before overrides.

Long because it is the one table of every parameter, each with its default, help
and bounds: ``forage params``, the docs and the checks at the door read it here.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from protocol.obstacles import ObstacleError, Obstacles, boundary_of, check_in_arena, obstacles_of

DISTRIBUTIONS = ("random", "clustered", "powerlaw")
PRESETS = ("paper", "canonical")
PLUGIN = "plugin"  # the group of a controller plugin's own parameters (``plugin.<name>``)
STRATEGY = "strategy"  # the group of a server strategy plugin's own (``strategy.<name>``)
HOOK = "hook"  # the group of a world hook's own (``hook.<name>``)
OPEN_GROUPS = (PLUGIN, STRATEGY, HOOK)  # their names are the plugin's to declare, not this schema's


def _in_open_group(name: str) -> bool:
    return name.partition(".")[0] in OPEN_GROUPS and "." in name


class ScenarioError(ValueError):
    """A scenario value is invalid; the message names the field."""


def _p(default: Any, doc: str, lo: float | None = None, hi: float | None = None, choices=()):
    return field(default=default, metadata={"doc": doc, "lo": lo, "hi": hi, "choices": choices})


@dataclass(frozen=True)
class WorldParams:
    tick_s: float = _p(1 / 16, "simulation tick (canonical ARGoS XML: 16 ticks/s)", 1e-3, 1.0)
    nest_radius_m: float = _p(0.25, "nest disc radius (canonical)", 0.05, 2.0)
    forage_margin_m: float = _p(0.085, "targets lie within side/2 minus this (canonical)", 0.0, 1.0)
    wall_inset_m: float = _p(0.0, "the walls' centre lines lie this far inside the arena's edge", 0.0, 1.0)
    replicate: int = _p(
        0, "0: the seed's own draws | k > 0: the seed's layout, every other random stream drawn afresh", 0, 1_000_000
    )
    profile: str = _p(
        "default",
        "argos: the items of ARGoS's foot-bot and CPFA-ARGoS's controller (docs/model.md) under the preset; "
        "argos_shipped: the same in CPFA-ARGoS's example's setup (no walls, its start grid and placement)",
        choices=("default", "argos", "argos_shipped"),
    )
    walls: bool = _p(True, "walls at the arena's edge; false: none, bodies kept in by their targets' forage range")
    placement: str = _p(
        "ours",
        "how a distribution is laid out: ours (docs/model.md) | cpfa_argos: CPFA-ARGoS's generator's rules",
        choices=("ours", "cpfa_argos"),
    )
    layout: str = _p("", "a layout to replay instead: one 'x y' pair (metres) a resource, ';' between")
    respawn: str = _p(
        "none",
        "a delivered resource: gone (none) | back where it lay (in_place) | back at a random free place "
        "(random), each after respawn_delay_s | its cluster back whole at a free place by the distribution's "
        "rule, after respawn_delay_s from the last one's delivery (distribution) | gone, and new ones arrive "
        "as a Poisson process (poisson)",
        choices=("none", "in_place", "random", "distribution", "poisson"),
    )
    respawn_delay_s: float = _p(
        0.0,
        "respawn in_place or random: this long after its delivery; distribution: after its cluster's last",
        0.0,
        1e6,
    )
    hook: str = _p("", "a world hook (forage_api.world): an installed one's name or package.module:Class")
    sample_s: float = _p(0.0, "record the measures over time every this many simulated seconds (0: not)", 0.0, 1e6)
    time_use: bool = _p(False, "record where the robots' time goes: phases, the edge, finds, give-ups (docs/worlds.md)")
    arrivals_per_min: float = _p(
        1.0,
        "respawn poisson: new resources a minute, at random free places (at most `resources` out at once)",
        0.0,
        1e4,
    )


@dataclass(frozen=True)
class RobotParams:
    radius_m: float = _p(0.085, "body radius (canonical foot-bot)", 0.01, 0.5)
    speed_mps: float = _p(0.16, "forward speed (canonical 16 cm/s)", 0.01, 2.0)
    turn_rate_rps: float = _p(1.14, "turn rate: wheels +-0.08 m/s over a 0.14 m axle", 0.1, 20.0)
    turn_tolerance_rad: float = _p(0.1, "turn in place until within this of the target", 0.001, 1.0)
    arrival_m: float = _p(0.05, "a travel target counts as reached within this (canonical)", 1e-3, 1.0)
    start_spacing_m: float = _p(0.3, "start lattice spacing around the nest (decided)", 0.18, 2.0)
    body: str = _p(
        "ours",
        "ours: closed-loop turn then drive; argos: CPFA-ARGoS's timed movements and avoidance (docs/model.md)",
        choices=("ours", "argos"),
    )
    axle_m: float = _p(0.14, "argos body: the wheels' separation (foot-bot)", 0.01, 1.0)
    turn_arc_cm_per_deg: float = _p(0.105, "argos body: wheel travel per degree its timed turns assume", 0.01, 1.0)
    avoid_cone_deg: float = _p(37.5, "argos body: obstacles within +-this of the heading set off avoidance", 0, 180)
    physics_steps: int = _p(
        10, "argos body: ARGoS dynamics2d's steps a tick; a new wheel speed acts from the second", 1, 100
    )
    # the judge's limits on a brain (protocol.judge), the same in every harness
    step_cpu_s: float = _p(
        0.5, "a brain's step() that uses this much CPU without answering fails (under the lockstep wait)", 0.01, 1.5
    )
    brain_memory_mib: float = _p(
        16.0, "a brain whose state holds more than this fails (measured every 256th answer)", 0.01, 4096
    )


@dataclass(frozen=True)
class SensingParams:
    reach_m: float = _p(0.13, "pick-up reach, resource centre to robot centre (canonical)", 0.01, 1.0)
    density_radius_m: float = _p(0.283, "radius of the density count at a find (canonical)", 0.0, 5.0)
    proximity_m: float = _p(0.1, "obstacle sensing range beyond the body (decided)", 0.0, 1.0)
    detect_while_travelling: bool = _p(False, "sense resources while departing too (CPFA senses only while searching)")
    proximity: str = _p(
        "nearest",
        "obstacles: the nearest one's bearing | ring: the foot-bot's 24 rays, their mean reading's bearing (ARGoS)",
        choices=("nearest", "ring"),
    )
    pick: str = _p(
        "nearest",
        "a find takes the nearest resource within reach | first: the first in the layout's order (CPFA-ARGoS)",
        choices=("nearest", "first"),
    )
    density_at: str = _p(
        "resource",
        "the density count's centre: the resource picked up | robot: the robot's position (CPFA-ARGoS)",
        choices=("resource", "robot"),
    )


@dataclass(frozen=True)
class SearchParams:
    step_m: float = _p(0.08, "correlated random walk step (canonical)", 0.005, 1.0)
    gate_s: float = _p(0.5, "decisions while searching every this many seconds", 1 / 16, 10.0)
    arrival_m: float = _p(
        0.224,
        "a step or spiral point counts as reached within this (reference: d^2 < 0.05)",
        1e-3,
        1.0,
    )
    gate_phase: str = _p(
        "global",
        "global: every brain's gates on the same ticks (reference); spread: robot i's i ticks later",
        choices=("global", "spread"),
    )
    walk: str = _p(
        "ours",
        "ours: steps turn from the walk's heading, reflected at the edge; argos: from the body's heading, "
        "informed steps only once at the last, the edge left to the body",
        choices=("ours", "argos"),
    )
    edge_target: str = _p(
        "kept",
        "a walk step past the forage range (walk argos): kept: the brain's target stays that step; "
        "held: where the robot stands, as CPFA-ARGoS's controller takes the body's replacement",
        choices=("kept", "held"),
    )


@dataclass(frozen=True)
class CpfaParams:
    p_switch_search: float = _p(0.765, "Ps: switch to searching while departing uninformed", 0, 1)
    switch_gate_s: float = _p(5.0, "Ps is drawn once every this many seconds", 1 / 16, 60)
    p_give_up: float = _p(0.0189, "Pr: give up searching, drawn at each give-up gate", 0, 1)
    give_up_gate_s: float = _p(5.0, "Pr is drawn once every this many seconds", 1 / 16, 60)
    uninformed_sigma_deg: float = _p(3.67, "sigma_u: uninformed walk turn spread (degrees)", 0, 180)
    informed_decay: float = _p(0.346, "lambda_id: informed search decay per informed step", 0, 10)
    site_fidelity_rate: float = _p(1.376, "lambda_sf: site fidelity rate", 0, 100)
    lay_pheromone_rate: float = _p(14.44, "lambda_lp: pheromone laying rate", 0, 100)
    pheromone_decay: float = _p(0.3375, "lambda_pd: pheromone decay per second", 0, 10)
    informed_turn: str = _p(
        "looping",
        "informed turn formula: looping (paper code base) | spread (canonical)",
        choices=("looping", "spread"),
    )
    start: str = _p(
        "lattice",
        "time 0: decide where it stands (lattice) | drive to the nest centre first and depart from there (centre)",
        choices=("lattice", "centre"),
    )
    waypoint_after_give_up: bool = _p(
        True, "after a give-up, still follow a pheromone waypoint if there is one (CPFA-ARGoS); false: leave uninformed"
    )
    survey: str = _p(
        "stand",
        "after a find: stand for a full turn's time | turns: face east, north, west, south, east (CPFA-ARGoS)",
        choices=("stand", "turns"),
    )


@dataclass(frozen=True)
class AvoidParams:
    bearing_deg: float = _p(80.0, "react to obstacles within +-this of the heading", 0, 180)
    drive_min_s: float = _p(0.5, "after turning away, drive straight at least this long", 0, 10)
    drive_max_s: float = _p(1.0, "... and at most this long", 0, 10)


@dataclass(frozen=True)
class PheromoneParams:
    min_weight: float = _p(0.001, "a waypoint is removed below this weight (canonical)", 0, 1)
    max_waypoints: int = _p(64, "server keeps at most this many waypoints (bounded memory)", 1, 10_000)


@dataclass(frozen=True)
class GcfaParams:
    queue_max: int = _p(20, "Q_max: visit queue capacity (paper)", 1, 1000)
    log_interval_s: float = _p(25.0, "log the position every this many seconds searching (paper)", 0.5, 1000)
    block_cells: int = _p(3, "side of the assigned block in cells (paper: 3 x 3)", 1, 9, choices=(1, 3, 5, 7, 9))
    spiral_radius_m: float = _p(0.5, "the 8 spiral points lie this far around a cell point", 0, 5)
    spiral_give_up: bool = _p(True, "Pr applies inside the spiral (reference code, Fig. 3b)")
    reserve_block: bool = _p(True, "the chosen block's centre cell gets +1 at once (reference)")


@dataclass(frozen=True)
class PlusParams:
    """GCFA+ (docs/gcfa_plus.md): GCFA's mechanisms one switch each, read only when the
    algorithm is ``gcfa_plus``; the defaults are the measured best combination."""

    sweep: bool = _p(
        True, "sweep each cell in lanes at most 2 x reach apart (the 0.5 m spiral leaves most of a 1 m cell unseen)"
    )
    lane_fraction: float = _p(
        0.8,
        "lane spacing as a fraction of 2 x reach (< 1: lanes overlap, for sensing every 0.5 s and bodies off the line)",
        0.1,
        1.0,
    )
    no_give_up: bool = _p(True, "Pr does not apply inside the block (a cut sweep wastes the trip)")
    sense_travel: bool = _p(True, "sense while travelling to and between cells (it is search too)")
    log_cells: bool = _p(True, "log each swept cell, not a position every 25 s (the server learns what was covered)")
    resume: bool = _p(True, "after a delivery, finish the unfinished block before a new one")
    sweep_over_fidelity: bool = _p(
        True, "a find in the block is followed up by the resumed sweep, not CPFA's site fidelity (with resume)"
    )
    return_when_done: bool = _p(True, "a finished block sends the robot home for a new one, not into the random walk")
    reserve_all: bool = _p(
        True, "reserve all the block's cells, not only its centre (blocks handed out together do not overlap)"
    )
    near_first: bool = _p(True, "among the least-visited blocks, the nearest to the nest (less blind travel)")


@dataclass(frozen=True)
class FaultParams:
    """Faults injected by the seeded link layer (protocol.links) and the fault schedule.

    Link families: observations (world -> brain wakes), commands (brain -> world),
    uploads (brain -> server requests), assignments (server -> brain replies).
    Latencies are simulated seconds, rounded to whole ticks.
    """

    observations_loss: float = _p(0.0, "probability a wake is lost", 0, 1)
    observations_latency_s: float = _p(0.0, "added latency of a wake", 0, 600)
    observations_jitter_s: float = _p(0.0, "uniform extra latency 0..this", 0, 600)
    commands_loss: float = _p(0.0, "probability a brain's answer is lost", 0, 1)
    commands_latency_s: float = _p(0.0, "added latency of an answer", 0, 600)
    commands_jitter_s: float = _p(0.0, "uniform extra latency 0..this", 0, 600)
    uploads_loss: float = _p(0.0, "probability a server request is lost", 0, 1)
    uploads_latency_s: float = _p(0.0, "added latency of a request", 0, 600)
    uploads_jitter_s: float = _p(0.0, "uniform extra latency 0..this", 0, 600)
    assignments_loss: float = _p(0.0, "probability a server reply is lost", 0, 1)
    assignments_latency_s: float = _p(0.0, "added latency of a reply", 0, 600)
    assignments_jitter_s: float = _p(0.0, "uniform extra latency 0..this", 0, 600)
    crash_robots: int = _p(0, "this many robots (drawn by seed) crash at crash_at_s", 0, 1024)
    crash_at_s: float = _p(0.0, "simulated time of the robot crashes", 0, 1e7)
    crash_restart_s: float = _p(-1.0, "a crashed robot restarts this long after (-1: never)", -1, 1e7)
    server_down_at_s: float = _p(0.0, "simulated time the server goes down", 0, 1e7)
    server_down_s: float = _p(0.0, "how long the server stays down (0: never down)", 0, 1e7)
    partition_at_s: float = _p(0.0, "netns deployments: the robots' link goes down then", 0, 1e7)
    partition_s: float = _p(0.0, "... for this long (0: no partition)", 0, 1e7)
    partition_host: str = _p("", "several hosts: whose link goes down (empty: the one robots' host)")
    host_down: str = _p("", "several hosts: this host is lost (its agent kills all it runs, router too)")
    host_down_at_s: float = _p(0.0, "simulated time the host is lost", 0, 1e7)
    host_down_s: float = _p(0.0, "... and it comes back this long after, with new boot ids (0: never)", 0, 1e7)
    nft_loss: float = _p(0.0, "netns deployments: real packet loss on the robots' link (nft)", 0, 1)
    brain_fault: str = _p(
        "stop",
        "a brain that fails (raises, or answers what the judge refuses): stop the run, or go on without its robot",
        choices=("stop", "go-on"),
    )

    @property
    def any(self) -> bool:
        return self != FaultParams()


PARAM_GROUPS: dict[str, type] = {
    "world": WorldParams,
    "robot": RobotParams,
    "sensing": SensingParams,
    "search": SearchParams,
    "cpfa": CpfaParams,
    "avoid": AvoidParams,
    "pheromone": PheromoneParams,
    "gcfa": GcfaParams,
    "plus": PlusParams,
    "faults": FaultParams,
}

# The canonical CPFA-ARGoS set (docs/model.md): Ps and Pr drawn every 0.5 s.
PRESET_VALUES: dict[str, dict[str, Any]] = {
    "paper": {},
    "canonical": {
        "cpfa.p_switch_search": 0.504,
        "cpfa.switch_gate_s": 0.5,
        "cpfa.p_give_up": 0.001,
        "cpfa.give_up_gate_s": 0.5,
        "cpfa.uninformed_sigma_deg": 7.0,
        "cpfa.informed_decay": 0.28,
        "cpfa.site_fidelity_rate": 4.27,
        "cpfa.lay_pheromone_rate": 3.75,
        "cpfa.pheromone_decay": 0.03,
        "cpfa.informed_turn": "spread",
    },
}


# world.profile = "argos": each item a quantity of ARGoS's foot-bot or CPFA-ARGoS's
# controller (docs/model.md gives the file and line of each, and its measured effect).
PROFILE_VALUES: dict[str, dict[str, Any]] = {
    "default": {},
    "argos": {
        "robot.body": "argos",
        "robot.radius_m": 0.085036758,
        "robot.turn_rate_rps": 2 * 0.08 / 0.14,  # wheels at +-8 cm/s, 0.14 m apart
        "robot.axle_m": 0.14,
        "robot.turn_arc_cm_per_deg": 0.105,
        "robot.avoid_cone_deg": 37.5,
        "robot.physics_steps": 10,
        "search.walk": "argos",
        "cpfa.survey": "turns",
        "cpfa.start": "centre",
        "cpfa.waypoint_after_give_up": True,
        # the reference runs' walls (scripts/argos/run.py: 5 cm thick, inside the edge): our
        # 1 cm-radius wall segments put their faces where those walls' faces are
        "world.wall_inset_m": 0.05 - 0.01,
    },
}
# CPFA-ARGoS's example as it ships (experiments/CPFAExample.xml): no walls, the foot-bots on
# a grid 0.2 m apart around the nest, resources where its own generator puts them
PROFILE_VALUES["argos_shipped"] = {
    **{k: v for k, v in PROFILE_VALUES["argos"].items() if k != "world.wall_inset_m"},
    "world.walls": False,
    "world.placement": "cpfa_argos",
    "robot.start_spacing_m": 0.2,
}


@dataclass(frozen=True)
class Params:
    world: WorldParams = WorldParams()
    robot: RobotParams = RobotParams()
    sensing: SensingParams = SensingParams()
    search: SearchParams = SearchParams()
    cpfa: CpfaParams = CpfaParams()
    avoid: AvoidParams = AvoidParams()
    pheromone: PheromoneParams = PheromoneParams()
    gcfa: GcfaParams = GcfaParams()
    plus: PlusParams = PlusParams()
    faults: FaultParams = FaultParams()

    def get(self, name: str) -> Any:
        group, key = _split(name)
        return getattr(getattr(self, group), key)


def parameter_names() -> list[str]:
    """Every settable parameter name, ``group.field``."""
    return [f"{g}.{f.name}" for g, cls in PARAM_GROUPS.items() for f in dataclasses.fields(cls)]


def parameter_doc(name: str) -> tuple[Any, str]:
    group, key = _split(name)
    f = {f.name: f for f in dataclasses.fields(PARAM_GROUPS[group])}[key]
    return f.default, f.metadata["doc"]


def _split(name: str) -> tuple[str, str]:
    group, _, key = name.partition(".")
    cls = PARAM_GROUPS.get(group)
    if cls is None or key not in {f.name for f in dataclasses.fields(cls)}:
        raise ScenarioError(f"{name}: unknown parameter (see `forage params` for the list)")
    return group, key


def coerce_param(name: str, value: Any) -> Any:
    """Check one parameter value against its type, range and choices. A controller
    plugin's ``plugin.*`` value is only checked for its shape here: the plugin declares
    the rest, and ``robot_agent.registry`` checks it against that."""
    if _in_open_group(name):
        return _plugin_value(name, value)
    group, key = _split(name)
    f = {f.name: f for f in dataclasses.fields(PARAM_GROUPS[group])}[key]
    md = f.metadata
    return check_value(name, value, f.default, md["lo"], md["hi"], md["choices"])


def check_value(name: str, value: Any, default: Any, lo=None, hi=None, choices=()) -> Any:
    """``value`` (or its text) as the type of ``default``, within [lo, hi] and ``choices``."""
    kind = type(default)
    if isinstance(value, str) and kind is not str:
        value = _parse_text(name, value, kind)
    value = _of_kind(name, value, kind)
    if choices and value not in choices:
        raise ScenarioError(f"{name}: {value!r} is not one of {', '.join(map(str, choices))}")
    if lo is not None and kind in (int, float) and not lo <= value <= hi:
        raise ScenarioError(f"{name}: {value} is outside [{lo}, {hi}]")
    return value


def _plugin_value(name: str, value: Any) -> Any:
    key = name.partition(".")[2]
    if not key.isidentifier():
        raise ScenarioError(f"{name}: a plugin parameter's name is a Python identifier")
    if isinstance(value, float) and not math.isfinite(value):
        raise ScenarioError(f"{name}: expected a finite number, got {value!r}")
    if not isinstance(value, (bool, int, float, str)):
        raise ScenarioError(f"{name}: expected a number, true or false, or text, got {value!r}")
    return value


def plugin_overrides(overrides, group: str = PLUGIN) -> dict[str, Any]:
    """The ``plugin.*`` (or ``strategy.*``) values of a scenario's overrides, by their
    names in the plugin."""
    return {k[len(group) + 1 :]: v for k, v in dict(overrides).items() if k.startswith(group + ".")}


def _of_kind(name: str, value: Any, kind: type) -> Any:
    """``value`` as a ``kind`` (a whole float counts as an int), or a ScenarioError."""
    if kind is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{name}: expected true or false, got {value!r}")
        return value
    if kind is int:
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{name}: expected a whole number, got {value!r}")
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{name}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ScenarioError(f"{name}: expected a finite number, got {value!r}")
        return float(value)
    if not isinstance(value, str):
        raise ScenarioError(f"{name}: expected text, got {value!r}")
    return value


def _parse_text(name: str, text: str, kind: type) -> Any:
    t = text.strip()
    if kind is bool:
        if t.lower() in ("true", "1", "yes", "on"):
            return True
        if t.lower() in ("false", "0", "no", "off"):
            return False
        raise ScenarioError(f"{name}: expected true or false, got {text!r}")
    try:
        return int(t) if kind is int else float(t)
    except ValueError:
        raise ScenarioError(f"{name}: expected a {'whole ' if kind is int else ''}number, got {text!r}") from None


def resolve_params(preset: str, overrides: dict[str, Any]) -> Params:
    values: dict[str, dict[str, Any]] = {g: {} for g in PARAM_GROUPS}
    profile = coerce_param("world.profile", overrides.get("world.profile", "default"))
    for name, value in {**PRESET_VALUES[preset], **PROFILE_VALUES[profile], **overrides}.items():
        if _in_open_group(name):
            continue
        group, key = _split(name)
        values[group][key] = coerce_param(name, value)
    p = Params(**{g: cls(**values[g]) for g, cls in PARAM_GROUPS.items()})
    if p.avoid.drive_min_s > p.avoid.drive_max_s:
        raise ScenarioError("avoid.drive_min_s: must not exceed avoid.drive_max_s")
    return p


@dataclass(frozen=True)
class Scenario:
    """Everything that defines a trial. The default is the paper's Experiment II."""

    arena_m: float = 14.0  # paper, Exp. I and II
    robots: int = 16  # paper
    resources: int = 48  # paper, Exp. II
    distribution: str = "random"
    algorithm: str = "gcfa"
    preset: str = "paper"
    seed: int = 0
    cell_m: float = 1.0  # grid cell side (paper: 14 x 14 cells at 14 m)
    time_limit_s: float = 20_000.0
    overrides: tuple[tuple[str, Any], ...] = ()
    server: str = ""  # the server strategy (central_server.strategies); "": the algorithm's own
    obstacles: tuple = ()  # protocol.obstacles: boxes, circles and polygons in the arena
    boundary: Any = None  # protocol.obstacles: the arena's shape inside its square, a box or a polygon

    def __post_init__(self) -> None:
        _check_number("arena_m", self.arena_m, 2.0, 200.0)
        _check_int("robots", self.robots, 1, 1024)
        _check_int("resources", self.resources, 1, 10_000)
        _check_int("seed", self.seed, 0, 2**63 - 1)
        _check_number("cell_m", self.cell_m, 0.1, 50.0)
        _check_number("time_limit_s", self.time_limit_s, 1.0, 1e7)
        if self.distribution not in DISTRIBUTIONS:
            raise ScenarioError(f"distribution: {self.distribution!r} is not one of {', '.join(DISTRIBUTIONS)}")
        if self.preset not in PRESETS:
            raise ScenarioError(f"preset: {self.preset!r} is not one of {', '.join(PRESETS)}")
        if not isinstance(self.algorithm, str) or not self.algorithm:
            raise ScenarioError(f"algorithm: expected a name, got {self.algorithm!r}")
        if not isinstance(self.server, str):
            raise ScenarioError(f"server: expected a name, got {self.server!r}")
        typed = {name: coerce_param(name, v) for name, v in dict(self.overrides).items()}
        object.__setattr__(self, "overrides", tuple(sorted(typed.items())))
        object.__setattr__(self, "_params", resolve_params(self.preset, dict(self.overrides)))
        if self.params.world.layout:
            points = layout_points(self.params.world.layout)
            if len(points) != self.resources:
                raise ScenarioError(f"world.layout: {len(points)} positions for {self.resources} resources")
            if any(abs(c) > self.arena_m / 2 for xy in points for c in xy):
                raise ScenarioError(f"world.layout: a position lies outside the {self.arena_m} m arena")
        lattice = math.ceil(math.sqrt(self.robots)) * self.params.robot.start_spacing_m
        if lattice > self.arena_m - 1.0:
            raise ScenarioError(
                f"robots: {self.robots} robots do not fit the start lattice in a {self.arena_m} m arena"
            )
        self._check_obstacles()
        self._check_respawn()

    def _check_respawn(self) -> None:
        w = self.params.world
        if w.respawn == "distribution" and (w.layout or w.placement != "ours"):
            which = "a replayed layout (world.layout)" if w.layout else "world.placement = cpfa_argos"
            raise ScenarioError(f"world.respawn: distribution lays clusters by our placement's rule; {which} has none")

    def _check_obstacles(self) -> None:
        try:
            obstacles, boundary = obstacles_of(self.obstacles), boundary_of(self.boundary)
            object.__setattr__(self, "obstacles", obstacles)
            object.__setattr__(self, "boundary", boundary)
            object.__setattr__(self, "_shapes", Obstacles(obstacles, boundary))
            if not self.shapes:
                return
            p = self.params
            cols = math.ceil(math.sqrt(self.robots))
            lattice = (cols - 1) / 2 * p.robot.start_spacing_m * math.sqrt(2) + p.robot.radius_m
            clear = max(p.world.nest_radius_m, lattice) + 2 * p.robot.radius_m
            check_in_arena(obstacles, self.arena_m, clear, boundary)
        except ObstacleError as exc:
            raise ScenarioError(str(exc)) from None
        if p.world.placement == "cpfa_argos":
            raise ScenarioError("world.placement: cpfa_argos places resources without regard to obstacles")
        if p.world.layout:
            points = np.array([complex(x, y) for x, y in layout_points(p.world.layout)])
            inside = np.flatnonzero(self.shapes.inside(points))
            if len(inside):
                raise ScenarioError(
                    f"world.layout: position {int(inside[0])} lies inside an obstacle or outside the boundary"
                )

    @property
    def params(self) -> Params:
        return self._params  # type: ignore[attr-defined]

    @property
    def shapes(self) -> Obstacles:
        """The obstacles' and the boundary's geometry (protocol.obstacles)."""
        return self._shapes  # type: ignore[attr-defined]

    @property
    def plus(self) -> PlusParams | None:
        """GCFA+'s mechanisms when they apply (algorithm gcfa_plus), else None."""
        return self.params.plus if self.algorithm == "gcfa_plus" else None

    @property
    def reach_m(self) -> float:
        """How far from the centre, in x and in y, a body can be, and so a brain's target
        and an uploaded position may lie: the walls' half-side; without walls a cell more,
        as a body kept in only by its targets' forage range overshoots the edge by
        centimetres, and a brain's next target from there lies past it (CPFA-ARGoS's walk
        and survey; its body, world.argos_body, replaces a target outside the forage range)."""
        return self.arena_m / 2 + (0.0 if self.params.world.walls else self.cell_m)

    @property
    def start_ticks(self) -> int:
        """The time-0 nest decisions are spread over this many ticks (robot i's at tick
        i mod start_ticks): 1 with global gates, one search gate with spread gates. Within
        them the robots wait on the start lattice, which counts as the nest."""
        p = self.params
        return max(1, round(p.search.gate_s / p.world.tick_s)) if p.search.gate_phase == "spread" else 1

    @property
    def grid_n(self) -> int:
        return math.ceil(self.arena_m / self.cell_m - 1e-9)

    def replace(self, **changes: Any) -> Scenario:
        return dataclasses.replace(self, **changes)

    def with_overrides(self, **named: Any) -> Scenario:
        return self.replace(overrides=tuple({**dict(self.overrides), **named}.items()))

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["overrides"] = dict(self.overrides)
        if not self.server:  # the algorithm's own: as a scenario was before it could name one
            del d["server"]
        if self.obstacles:
            d["obstacles"] = [o.to_dict() for o in self.obstacles]
        else:  # an open arena: as a scenario was before it could hold obstacles
            del d["obstacles"]
        if self.boundary is not None:
            d["boundary"] = self.boundary.to_dict()
        else:  # the square alone: as a scenario was before it could have another shape
            del d["boundary"]
        return d

    def hash(self) -> str:
        """Stable hash of everything but the seed, for grouping and resume keys."""
        d = self.to_dict()
        d.pop("seed")
        blob = json.dumps(d, sort_keys=True, default=str).encode()
        return hashlib.sha256(blob).hexdigest()[:16]


def layout_points(text: str) -> list[tuple[float, float]]:
    """``world.layout``'s positions: 'x y' pairs separated by ';'."""
    points = []
    for pair in text.split(";"):
        parts = pair.split()
        try:
            x, y = (float(v) for v in parts)
        except ValueError:
            raise ScenarioError(f"world.layout: {pair.strip()!r} is not an 'x y' pair of numbers") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ScenarioError(f"world.layout: {pair.strip()!r} is not a finite position")
        points.append((x, y))
    return points


def layout_text(points) -> str:
    """Positions as ``world.layout`` writes them (to the micrometre)."""
    return ";".join(f"{x:.6f} {y:.6f}" for x, y in points)


SCENARIO_FIELDS = tuple(f.name for f in dataclasses.fields(Scenario) if f.name != "overrides")


def _check_number(name: str, value: Any, lo: float, hi: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{name}: expected a number, got {value!r}")
    if not lo <= value <= hi:
        raise ScenarioError(f"{name}: {value} is outside [{lo}, {hi}]")


def _check_int(name: str, value: Any, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(f"{name}: expected a whole number, got {value!r}")
    if not lo <= value <= hi:
        raise ScenarioError(f"{name}: {value} is outside [{lo}, {hi}]")


def scenario_from_mapping(data: dict[str, Any], base: Scenario | None = None) -> Scenario:
    """Build a scenario from a TOML-like mapping; ``params`` may nest or use dotted keys."""
    data = dict(data)
    overrides = dict((base or Scenario()).overrides)
    params = data.pop("params", {})
    if not isinstance(params, dict):
        raise ScenarioError("params: expected a table of parameter values")
    overrides.update(_flatten(params))
    flat = data.pop("overrides", {})  # the form to_dict() writes
    if not isinstance(flat, dict):
        raise ScenarioError("overrides: expected a table of parameter values")
    overrides.update(flat)
    unknown = set(data) - set(SCENARIO_FIELDS)
    if unknown:
        raise ScenarioError(
            f"{sorted(unknown)[0]}: unknown scenario field (known: {', '.join(SCENARIO_FIELDS)}, params)"
        )
    if isinstance(data.get("arena_m"), int):
        data["arena_m"] = float(data["arena_m"])
    return (base or Scenario()).replace(**data, overrides=tuple(overrides.items()))


def _flatten(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


def read_toml(path: str | Path, what: str, error: type[Exception] = ScenarioError) -> dict:
    """A TOML file as a dict; a missing or invalid file is a clear ``error`` naming ``what``."""
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise error(f"{what} {path}: not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{what} {path}: not valid TOML ({exc})") from None


def load_fault_plan(path: str | Path, scenario: Scenario) -> Scenario:
    """Apply a fault-plan file (a ``[faults]`` table of faults.* values) to a scenario."""
    data = read_toml(path, "fault plan")
    table = data.get("faults")
    if not isinstance(table, dict):
        raise ScenarioError(f"fault plan {path}: expected a [faults] table")
    others = sorted(set(data) - {"faults"})
    if others:
        raise ScenarioError(f"fault plan {path}: {others[0]}: unknown key (a fault plan is one [faults] table)")
    try:
        return scenario.with_overrides(**{f"faults.{k}": v for k, v in _flatten(table).items()})
    except ScenarioError as exc:
        raise ScenarioError(f"fault plan {path}: {exc}") from None


def load_scenario(path: str | Path, base: Scenario | None = None) -> Scenario:
    """A scenario file; any bad key or value is one ScenarioError naming the file."""
    data = read_toml(path, "scenario file")
    try:
        return scenario_from_mapping(data, base)
    except ScenarioError as exc:
        raise ScenarioError(f"scenario file {path}: {exc}") from None


def parse_assignment(text: str) -> tuple[str, str]:
    """Split ``NAME=VALUE`` from ``--set``."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise ScenarioError(f"--set {text!r}: expected NAME=VALUE, e.g. search.arrival_m=0.05")
    name = name.strip()
    if _in_open_group(name):
        _plugin_value(name, value)
    else:
        _split(name)
    return name, value.strip()
