"""The messages between world, brain and server, as immutable named tuples.

Both harnesses pass these very objects: the in-process engine by direct calls,
the distributed emulation encoded by ``protocol.codec``. (Named tuples rather
than frozen dataclasses: a brain is woken tens of thousands of times per
simulated hour, and a tuple is built several times faster.)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

Point = tuple[float, float]


class ServerRequest(NamedTuple):
    """What a brain standing in the nest asks of the server (one per nest visit)."""

    robot_id: int | None = None  # its own robot id (None: the harness fills it in); any other is an impostor
    boot_id: int | None = None  # its own boot id, Setup.boot_id (None: the harness fills it in)
    trip: int | None = None  # the upload's key with robot_id and boot_id (None: the harness numbers it)
    batch: tuple[Point, ...] = ()  # frozen visit queue (GCFA), uploaded once
    lay_at: Point | None = None  # lay a pheromone waypoint here
    want_waypoint: bool = False  # choose a pheromone waypoint for me
    want_block: bool = False  # no waypoint: assign a least-visited block (GCFA)


class ServerReply(NamedTuple):
    """The server's answer to a request, attached to a later wake (``Observation.reply``)."""

    robot_id: int  # the robot it answers
    trip: int  # the request's trip
    acked: bool  # the batch (if any) is stored durably
    waypoint: Point | None = None  # a pheromone waypoint to follow (asked with want_waypoint)
    block: tuple[int, int] | None = None  # centre cell (ix, iy) of the assigned block
    error: str | None = None  # a clear reason when the request was refused
    fields: Mapping[str, bool | int | float | str] = {}  # the server strategy's own (at most 8, short)


class NestTruth(NamedTuple):
    """What the world knows of a robot whose request the server handles: its checks' facts."""

    in_nest: bool  # counts as in the nest, and alive: it may be served
    visit: int  # its nest visits so far (0: still at its start)
    tick: int  # the world's tick these facts are of
    passed: Mapping[int, int] = {}  # asked grid cell (ix * n + iy) -> last tick its body stood there, -1: never


class Observation(NamedTuple):
    """What the world tells a brain when it wakes it."""

    robot_id: int  # whose body this is
    tick: int  # the world's tick (world.tick_s seconds each) this wake is of
    x: float  # the body's position, metres from the nest's centre (the arena's centre)
    y: float  # metres
    heading: float  # radians, counter-clockwise from +x
    in_nest: bool  # within the nest disc (world.nest_radius_m), or at its start
    carrying: bool  # holding a resource
    arrived: bool = False  # reached the set-point since the last command
    picked_up: bool = False  # the gripper took a resource at this wake
    density: int = 0  # 1 + remaining resources within the density radius of the find
    delivered: bool = False  # dropped a resource in the nest since the last wake
    reply: ServerReply | None = None  # filled in by the harness, never by the world
    server_lost: bool = False  # harness: the server did not answer in time


class Command(NamedTuple):
    """A brain's answer: a set-point, when to wake it, and maybe a server request."""

    target: Point | None  # None: stop where you are
    wake_tick: int  # wake me at this tick at the latest
    tolerance_m: float = 0.05  # the set-point counts as reached within this
    sense: bool = False  # pick up a resource within reach when woken
    state: str = ""  # brain state name, for telemetry
    request: ServerRequest | None = None  # asked of the server (only heard while in the nest)
    stop: bool = False  # the body drops the movement it is making first (the argos body's Stop())
