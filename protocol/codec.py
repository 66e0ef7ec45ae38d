"""The wire format: msgpack maps with a protocol version, validated field by field.

``encode(kind, message)`` and ``decode(kind, payload)`` are the only way a node
reads or writes a message. Anything malformed, truncated, oversized, of the
wrong kind or version, or with a wrong-typed or out-of-range field raises
``ProtocolError`` with a reason a person can act on; nothing half-decoded is
ever returned. docs/protocol.md describes every field.

Long because every message's schema is here: what the wire accepts is read in one file.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import msgpack

from protocol.messages import Command

PROTOCOL_VERSION = 6
MAX_BYTES = {  # size caps per kind; larger payloads are rejected before decoding
    "wake": 1024,
    "cmd": 1024,
    "request": 8192,
    "reply": 1024,
    "tick_end": 65536,
    "tick_done": 1024,
    "truth_query": 65536,
    "truth": 196608,
    "telemetry": 1 << 20,
    "grid": 1 << 20,
    "procs": 1 << 18,
}
MAX_ROBOTS = 4096
MAX_COORD = 1e4
MAX_BATCH = 256
MAX_RESOURCES = 10_000
MAX_EVENTS = 50  # a telemetry message carries the events since the one before, at most these
MAX_COUNTERS = 256
MAX_GRID_N = 2000
MAX_REPLY_FIELDS = 8  # a server strategy's own fields in a reply: at most these, each
FIELD_TEXT = 32  # key and text value of at most this many characters
# "tenth": the delivery that completed the next tenth of the resources, at its own tick
EVENTS = ("stall", "died", "replaced", "revive", "server-up", "server-down", "tenth")


class ProtocolError(ValueError):
    """A message that cannot be accepted; ``reason`` is a short machine-readable tag."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


Check = Callable[[str, Any], Any]


def _int(lo: int, hi: int) -> Check:
    def check(name, v):
        if type(v) is int and lo <= v <= hi:  # the common case, first (every wake, every answer)
            return v
        if isinstance(v, bool) or not isinstance(v, int):
            raise ProtocolError("wrong-type", f"{name} must be an integer, got {type(v).__name__}")
        if not lo <= v <= hi:
            raise ProtocolError("out-of-range", f"{name}={v} outside [{lo}, {hi}]")
        return v

    return check


def _float(lim: float = MAX_COORD, lo: float | None = None) -> Check:
    """A finite number within +-lim (within [lo, lim] when ``lo`` is given)."""
    low = -lim if lo is None else lo

    def check(name, v):
        if type(v) is float and low <= v <= lim:  # the common case, first (NaN fails the comparison)
            return v
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ProtocolError("wrong-type", f"{name} must be a number, got {type(v).__name__}")
        v = float(v)
        if not math.isfinite(v) or not low <= v <= lim:
            raise ProtocolError("out-of-range", f"{name}={v} is not a finite number within [{low:g}, {lim:g}]")
        return v

    return check


def _bool(name, v):
    if v is True or v is False:  # the only two bools
        return v
    raise ProtocolError("wrong-type", f"{name} must be true or false, got {type(v).__name__}")


def _str(maxlen: int) -> Check:
    def check(name, v):
        if not isinstance(v, str) or len(v) > maxlen:
            raise ProtocolError("wrong-type", f"{name} must be text of at most {maxlen} chars")
        return v

    return check


def _optional(inner: Check) -> Check:
    def check(name, v):
        return None if v is None else inner(name, v)

    return check


# The containers check their items under the container's own name first, and only when an
# item fails again under its indexed one (the checks are pure: it fails the same way), so
# that the common message costs no name a field
def _pair(item: Check) -> Check:
    def check(name, v):
        if not isinstance(v, (list, tuple)) or len(v) != 2:
            raise ProtocolError("wrong-type", f"{name} must be a pair")
        try:
            return (item(name, v[0]), item(name, v[1]))
        except ProtocolError:
            return (item(f"{name}[0]", v[0]), item(f"{name}[1]", v[1]))

    return check


def _row(*items: Check) -> Check:
    def check(name, v):
        if not isinstance(v, (list, tuple)) or len(v) != len(items):
            raise ProtocolError("wrong-type", f"{name} must be a list of {len(items)}")
        try:
            return tuple(c(name, x) for c, x in zip(items, v))
        except ProtocolError:
            return tuple(c(f"{name}[{i}]", x) for i, (c, x) in enumerate(zip(items, v)))

    return check


def _list(item: Check, maxlen: int, too_long: str = "wrong-type") -> Check:
    def check(name, v):
        if not isinstance(v, (list, tuple)):
            raise ProtocolError("wrong-type", f"{name} must be a list")
        if len(v) > maxlen:
            raise ProtocolError(too_long, f"{name} has {len(v)} items, at most {maxlen}")
        try:
            return tuple(item(name, x) for x in v)
        except ProtocolError:
            return tuple(item(f"{name}[{i}]", x) for i, x in enumerate(v))

    return check


def _one_of(choices: tuple[str, ...]) -> Check:
    def check(name, v):
        if v not in choices:
            raise ProtocolError("out-of-range", f"{name} must be one of {', '.join(choices)}")
        return v

    return check


def _number(name, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ProtocolError("wrong-type", f"{name} must be a number, got {type(v).__name__}")
    if isinstance(v, float) and not math.isfinite(v):
        raise ProtocolError("out-of-range", f"{name} must be finite")
    return v


def _map(key: Check, value: Check, maxlen: int) -> Check:
    def check(name, v):
        if not isinstance(v, dict) or len(v) > maxlen:
            raise ProtocolError("wrong-type", f"{name} must be a map of at most {maxlen}")
        return {key(f"{name} key", k): value(f"{name}[{k!r}]", x) for k, x in v.items()}

    return check


def _fields(*fields: tuple[str, Check]) -> Check:
    """A map with exactly these fields (for nested messages)."""

    def check(name, v):
        if not isinstance(v, dict):
            raise ProtocolError("wrong-type", f"{name} must be a map")
        missing = [f for f, _ in fields if f not in v]
        if missing:
            raise ProtocolError("missing-field", f"{name} lacks {missing[0]}")
        return {f: c(f"{name}.{f}", v[f]) for f, c in fields}

    return check


def _digits(name, v):
    if not isinstance(v, str) or not v.isascii() or not v.isdigit() or len(v) > 4:
        raise ProtocolError("wrong-type", f"{name} must be a robot id as text")
    ROBOT(name, int(v))
    return v


def _scalar(name, v):
    """A reply field's value: true/false, a whole number, a finite number or short text."""
    if v is True or v is False or (type(v) is int and abs(v) <= 2**53):
        return v
    if type(v) is float:
        return _number(name, v)
    if type(v) is str and len(v) <= FIELD_TEXT:
        return v
    raise ProtocolError("wrong-type", f"{name} must be true/false, a number or text of at most {FIELD_TEXT} chars")


REPLY_FIELDS = _map(_str(FIELD_TEXT), _scalar, MAX_REPLY_FIELDS)
ROBOT = _int(0, MAX_ROBOTS - 1)
TICK = _int(0, 2**62)
U32 = _int(0, 2**32 - 1)
BOOT = _int(0, 2**31 - 1)  # a robot process's random boot id
BOUND_BOOT = _int(-1, 2**31 - 1)  # -1: no live process bound
POINT = _pair(_float())
COUNT = _int(0, 2**31)
SECONDS = _float(1e9, lo=0.0)
COUNTERS = _map(_str(64), _number, MAX_COUNTERS)
VISIT = _int(0, 2**62)
MAX_CELLS_ASKED = 4 * (MAX_BATCH + 1)  # each position of a batch and a pheromone: up to four cells
CELLS = _list(_int(0, MAX_GRID_N * MAX_GRID_N - 1), MAX_CELLS_ASKED)
PASSED = _list(_int(-1, 2**62), MAX_CELLS_ASKED)
ROBOT_ROW = _row(
    _float(), _float(), _float(10.0), _str(32), _bool, _bool, U32, _int(0, MAX_BATCH), SECONDS
)  # x, y, heading, state, carrying, alive,
# trips, queue_fill, heard_s_ago


SCHEMAS: dict[str, tuple[tuple[str, Check], ...]] = {
    "wake": (
        ("robot_id", ROBOT),
        ("tick", TICK),
        ("x", _float()),
        ("y", _float()),
        ("heading", _float(10.0)),
        ("in_nest", _bool),
        ("carrying", _bool),
        ("arrived", _bool),
        ("picked_up", _bool),
        ("density", _int(0, 100_000)),
        ("delivered", _bool),
        ("sent_tick", TICK),
    ),
    "cmd": (
        ("robot_id", ROBOT),
        ("boot_id", BOOT),
        ("tick", TICK),
        ("target", _optional(POINT)),
        ("wake_tick", TICK),
        ("tolerance_m", _float(100.0, lo=0.0)),
        ("sense", _bool),
        ("stop", _bool),
        ("state", _str(32)),
        ("request_tick", _int(-1, 2**62)),
        ("trips", U32),
        ("queue_fill", _int(0, MAX_BATCH)),
        ("self_woken", _bool),
    ),
    "request": (
        ("robot_id", ROBOT),
        ("boot_id", BOOT),
        ("trip", U32),
        ("tick", TICK),
        ("batch", _list(POINT, MAX_BATCH, "batch-too-long")),
        ("lay_at", _optional(POINT)),
        ("want_waypoint", _bool),
        ("want_block", _bool),
    ),
    "reply": (
        ("robot_id", ROBOT),
        ("trip", U32),
        ("acked", _bool),
        ("waypoint", _optional(POINT)),
        ("block", _optional(_pair(_int(0, 100_000)))),
        ("error", _optional(_str(200))),
        ("fields", REPLY_FIELDS),
        ("deliver_tick", TICK),
    ),
    # requests: robot, may upload, its bound boot, its nest visit
    "tick_end": (
        ("tick", TICK),
        ("time_s", SECONDS),
        ("requests", _list(_row(ROBOT, _bool, BOUND_BOOT, VISIT), MAX_ROBOTS)),
    ),
    "tick_done": (("tick", TICK), ("handled", COUNT)),
    # cells: robot, the grid cells whose last passing the server asks
    "truth_query": (("robot_ids", _list(ROBOT, MAX_ROBOTS)), ("cells", _list(_row(ROBOT, CELLS), MAX_ROBOTS))),
    # robots: robot, x, y, in the nest, alive, bound boot, nest visit, last tick in each asked cell
    "truth": (
        ("tick", TICK),
        ("robots", _list(_row(ROBOT, _float(), _float(), _bool, _bool, BOUND_BOOT, VISIT, PASSED), MAX_ROBOTS)),
    ),
    "telemetry": (
        ("tick", TICK),
        ("tick_s", _float(10.0, lo=1e-4)),  # the tick's length: simulated s = tick * tick_s
        ("time_s", SECONDS),
        ("delivered", COUNT),
        ("total", COUNT),
        ("robots", _list(ROBOT_ROW, MAX_ROBOTS)),
        ("resources", _list(POINT, MAX_RESOURCES)),
        ("events", _list(_row(TICK, _one_of(EVENTS), _int(-1, MAX_ROBOTS - 1)), MAX_EVENTS)),
        ("counters", COUNTERS),
        ("done", _bool),
        ("wall_s", SECONDS),
    ),
    "grid": (
        ("n", _int(1, MAX_GRID_N)),
        ("cell_m", _float(lo=1e-3)),
        ("visits", _list(COUNT, MAX_GRID_N * MAX_GRID_N)),
        ("reservations", _list(COUNT, MAX_GRID_N * MAX_GRID_N)),
        ("waypoints", _list(_row(_float(), _float(), SECONDS), 4096)),
        ("counters", COUNTERS),
    ),
    "procs": (
        (
            "procs",
            _fields(
                ("robots", _map(_digits, _row(_optional(_int(0, 2**31)), _float(1e6, lo=0.0)), MAX_ROBOTS)),
                ("events", _list(_str(200), 256)),
            ),
        ),
    ),
}


def _grid_shape(msg: dict[str, Any]) -> None:
    cells = msg["n"] * msg["n"]
    for name in ("visits", "reservations"):
        if len(msg[name]) != cells:
            raise ProtocolError("wrong-type", f"grid {name} must have n*n = {cells} counts, got {len(msg[name])}")


WHOLE_CHECKS: dict[str, Callable[[dict[str, Any]], None]] = {"grid": _grid_shape}


def encode(kind: str, message: Any, **extra: Any) -> bytes:
    """Encode a message (a named tuple, or a mapping) of ``kind`` with the version."""
    fields = message._asdict() if hasattr(message, "_asdict") else dict(message)
    fields.update(extra)
    body = {"v": PROTOCOL_VERSION, "k": kind}
    for name, _ in SCHEMAS[kind]:
        body[name] = fields[name]
    data = msgpack.packb(body, use_bin_type=True)
    if len(data) > MAX_BYTES[kind]:
        raise ProtocolError("too-large", f"{kind} message of {len(data)} bytes exceeds {MAX_BYTES[kind]}")
    return data


def decode(kind: str, payload: bytes | bytearray | memoryview) -> dict[str, Any]:
    """Decode and validate a ``kind`` message into a dict of checked fields."""
    data = bytes(payload)
    limit = MAX_BYTES[kind]
    if len(data) > limit:
        raise ProtocolError("too-large", f"{kind} message of {len(data)} bytes exceeds {limit}")
    try:
        # every item takes a byte at least: no length bound beyond the payload's own
        body = msgpack.unpackb(
            data,
            raw=False,
            strict_map_key=True,
            max_str_len=limit,
            max_bin_len=limit,
            max_ext_len=0,
            max_array_len=limit,
            max_map_len=min(limit, MAX_ROBOTS),
        )
    except Exception as exc:  # msgpack raises many types on garbage and truncation
        raise ProtocolError("malformed", f"{kind} payload is not valid msgpack ({type(exc).__name__})") from None
    if not isinstance(body, dict):
        raise ProtocolError("malformed", f"{kind} payload must be a map")
    if body.get("v") != PROTOCOL_VERSION:
        raise ProtocolError("version", f"protocol version {body.get('v')!r}, this node speaks {PROTOCOL_VERSION}")
    if body.get("k") != kind:
        raise ProtocolError("wrong-kind", f"expected a {kind} message, got {body.get('k')!r}")
    return check_fields(kind, body)


# fields added to a kind since its protocol version: absent (a recorded trace, an older
# peer), they are these
ADDED: dict[tuple[str, str], Any] = {("reply", "fields"): {}}


def check_fields(kind: str, body: Any) -> dict[str, Any]:
    """The fields of a ``kind`` message, each checked by its schema (a message decoded
    from the wire, or one a brain answers before it is sent anywhere)."""
    out = {}
    for name, check in SCHEMAS[kind]:
        if name not in body:
            if (kind, name) in ADDED:
                out[name] = ADDED[kind, name]
                continue
            raise ProtocolError("missing-field", f"{kind} message lacks {name}")
        out[name] = check(name, body[name])
    if kind in WHOLE_CHECKS:
        WHOLE_CHECKS[kind](out)
    return out


def as_message(cls, fields: dict[str, Any]):
    """The shared named tuple (Observation, ServerRequest, ServerReply) from decoded fields;
    wire-only fields (ticks stamped by the transport) are left out."""
    return cls(**{k: v for k, v in fields.items() if k in cls._fields})


def command_from(fields: dict[str, Any]) -> Command:
    return Command(
        target=fields["target"],
        wake_tick=fields["wake_tick"],
        tolerance_m=fields["tolerance_m"],
        sense=fields["sense"],
        state=fields["state"],
        stop=fields["stop"],
    )
