"""The wire format on its own: every kind round-trips, and bad input is a typed error."""

import msgpack
import pytest

from protocol import codec
from protocol.messages import Command, Observation, ServerReply, ServerRequest

GOOD = {
    "wake": (Observation(3, 10, 1.5, -2.0, 0.5, True, False), {"sent_tick": 10}),
    "cmd": (
        Command((1.0, 2.0), 20, 0.1, True, "search"),
        {"robot_id": 3, "boot_id": 7, "tick": 10, "request_tick": -1, "trips": 2, "queue_fill": 4, "self_woken": True},
    ),
    "request": (ServerRequest(3, 7, 2, ((1.0, 1.0), (2.0, 2.0)), None, False, True), {"tick": 10}),
    "reply": (ServerReply(3, 2, True, None, (4, 5)), {"deliver_tick": 11}),
    "tick_end": ({"tick": 10, "time_s": 0.625, "requests": [[3, True, 7, 2], [5, False, -1, 0]]}, {}),
    "truth_query": ({"robot_ids": [0, 3, 4095], "cells": [[3, [0, 17, 195]]]}, {}),
    "truth": (
        {"tick": 10, "robots": [[0, 0.1, -0.2, True, True, 77, 1, []], [3, 5.0, 5.0, False, True, -1, 4, [9, -1, 3]]]},
        {},
    ),
    "telemetry": (
        {
            "tick": 16,
            "tick_s": 0.0625,
            "time_s": 1.0,
            "delivered": 1,
            "total": 2,
            "robots": [[0.5, -0.5, 1.0, "searching", False, True, 1, 3, 0.25]],
            "resources": [[1.0, 2.0]],
            "events": [[3, "stall", 0], [4, "server-up", -1]],
            "counters": {"wakes": 5, "latency_p99_ms": 1.5},
            "done": False,
            "wall_s": 0.5,
        },
        {},
    ),
    "grid": (
        {
            "n": 2,
            "cell_m": 1.0,
            "visits": [0, 1, 2, 3],
            "reservations": [0, 0, 1, 0],
            "waypoints": [[0.5, 0.5, 10.0]],
            "counters": {"visits": 6},
        },
        {},
    ),
    "procs": (
        {"procs": {"robots": {"0": [123, 20.5], "1": [None, 0.0]}, "events": ["robot 1 exited with code 9"]}},
        {},
    ),
}


@pytest.mark.parametrize("kind", sorted(GOOD))
def test_every_kind_round_trips(kind):
    message, extra = GOOD[kind]
    fields = codec.decode(kind, codec.encode(kind, message, **extra))
    source = message._asdict() if hasattr(message, "_asdict") else message
    for name, value in {**source, **extra}.items():
        if name in fields:
            assert fields[name] == _tuples(value), name


def _tuples(v):
    """Lists as the decoder gives them back: tuples, all the way down."""
    if isinstance(v, dict):
        return {k: _tuples(x) for k, x in v.items()}
    return tuple(map(_tuples, v)) if isinstance(v, (list, tuple)) else v


def _raw(kind, **fields):
    body = {"v": codec.PROTOCOL_VERSION, "k": kind}
    body.update(fields)
    return msgpack.packb(body)


BAD = [
    ("truth_query", b"", "malformed"),
    ("truth_query", b"\xc1", "malformed"),
    ("truth_query", msgpack.packb([1, 2]), "malformed"),
    ("truth_query", msgpack.packb({"v": 1, "k": "truth_query", "robot_ids": [0]}), "version"),
    ("truth_query", _raw("truth"), "wrong-kind"),
    ("truth_query", _raw("truth_query"), "missing-field"),
    ("truth_query", _raw("truth_query", robot_ids=[0, "one"], cells=[]), "wrong-type"),
    ("truth_query", _raw("truth_query", robot_ids=[-1], cells=[]), "out-of-range"),
    ("truth_query", _raw("truth_query", robot_ids=list(range(codec.MAX_ROBOTS + 1)), cells=[]), "wrong-type"),
    ("truth_query", _raw("truth_query", robot_ids=[0], cells=[[0, [-1]]]), "out-of-range"),
    (
        "truth_query",
        _raw("truth_query", robot_ids=[0], cells=[[0, list(range(codec.MAX_CELLS_ASKED + 1))]]),
        "wrong-type",
    ),
    ("truth_query", b"\x00" * 70_000, "too-large"),
    ("truth", _raw("truth", tick=1, robots=[[0, 0.0, 0.0, True, True, 1, 0]]), "wrong-type"),
    ("truth", _raw("truth", tick=1, robots=[[0, float("nan"), 0.0, True, True, 1, 0, []]]), "out-of-range"),
    ("truth", _raw("truth", tick=1, robots=[[0, 0.0, 0.0, 1, True, 1, 0, []]]), "wrong-type"),
    ("truth", _raw("truth", tick=1, robots=[[0, 0.0, 0.0, True, True, 1, -1, []]]), "out-of-range"),
    ("truth", _raw("truth", tick=1, robots=[[0, 0.0, 0.0, True, True, 1, 0, [-2]]]), "out-of-range"),
    ("tick_end", _raw("tick_end", tick=1, time_s=0.0, requests=[[0, True, 1]]), "wrong-type"),
    ("tick_end", _raw("tick_end", tick=1, time_s=-1.0, requests=[]), "out-of-range"),
    ("tick_end", _raw("tick_end", tick=1, time_s=0.0, requests=[[0, True, 2**31, 0]]), "out-of-range"),
    ("tick_end", _raw("tick_end", tick=1, time_s=0.0, requests=[[0, True, 1, -1]]), "out-of-range"),
    ("cmd", _raw("cmd", robot_id=True), "wrong-type"),
]


def _cmd(**changes):
    fields = {
        "robot_id": 3,
        "boot_id": 7,
        "tick": 10,
        "target": [1.0, 2.0],
        "wake_tick": 20,
        "tolerance_m": 0.1,
        "sense": True,
        "stop": False,
        "state": "search",
        "request_tick": -1,
        "trips": 2,
        "queue_fill": 4,
        "self_woken": False,
    }
    return _raw("cmd", **{**fields, **changes})


def _request(**changes):
    fields = {
        "robot_id": 3,
        "boot_id": 7,
        "trip": 1,
        "tick": 10,
        "batch": [],
        "lay_at": None,
        "want_waypoint": False,
        "want_block": True,
    }
    return _raw("request", **{**fields, **changes})


def _telemetry(**changes):
    message, _ = GOOD["telemetry"]
    return _raw("telemetry", **{**message, **changes})


def _grid(**changes):
    message, _ = GOOD["grid"]
    return _raw("grid", **{**message, **changes})


# ranges the protocol implies, and observers' messages typed all the way down
BAD += [
    ("cmd", _cmd(tolerance_m=-0.5), "out-of-range"),
    ("cmd", _cmd(boot_id=2**31), "out-of-range"),
    ("request", _request(boot_id=2**31), "out-of-range"),
    ("request", _request(batch=[[1.0, 1.0]] * 257), "batch-too-long"),
    ("telemetry", _telemetry(events="x"), "wrong-type"),
    ("telemetry", _telemetry(events=[[1, "pwned", 0]]), "out-of-range"),
    ("telemetry", _telemetry(counters=[1]), "wrong-type"),
    ("telemetry", _telemetry(counters={"wakes": "many"}), "wrong-type"),
    ("telemetry", _telemetry(robots=[[0.0, 0.0, 0.0, "s", False, True, 1]]), "wrong-type"),
    ("telemetry", _telemetry(robots=[[0.0, 0.0, 0.0, "s" * 33, False, True, 1, 0, 0.0]]), "wrong-type"),
    ("telemetry", _telemetry(resources=[[1.0]]), "wrong-type"),
    ("grid", _grid(visits=[1, 2, 3]), "wrong-type"),
    ("grid", _grid(visits=[0, 0, -1, 0]), "out-of-range"),
    ("grid", _grid(waypoints=[["x", 0.0, 0.0]]), "wrong-type"),
    ("procs", _raw("procs", procs=[]), "wrong-type"),
    ("procs", _raw("procs", procs={"robots": {"zero": [1, 1.0]}, "events": []}), "wrong-type"),
    ("procs", _raw("procs", procs={"robots": {}, "events": [1]}), "wrong-type"),
    ("procs", _raw("procs", procs={"robots": {}}), "missing-field"),
]


def test_a_full_batch_of_float_points_fits_the_request_cap():
    batch = tuple((1234.5678 + i / 7, -4321.125 - i / 3) for i in range(codec.MAX_BATCH))
    payload = codec.encode("request", ServerRequest(3, 2**31 - 1, 2**32 - 1, batch, (1.5, 2.5), True, True), tick=2**40)
    assert len(codec.decode("request", payload)["batch"]) == codec.MAX_BATCH


@pytest.mark.parametrize(("kind", "payload", "reason"), BAD)
def test_bad_input_is_a_typed_error(kind, payload, reason):
    with pytest.raises(codec.ProtocolError) as exc:
        codec.decode(kind, payload)
    assert exc.value.reason == reason


def test_a_message_over_its_cap_is_not_encoded():
    rows = [[i, 1.0, 1.0, True, True, 2**31 - 1, 2**20, []] for i in range(codec.MAX_ROBOTS)]
    codec.encode("truth", {"tick": 1, "robots": rows})  # the largest run fits
    with pytest.raises(codec.ProtocolError) as exc:
        codec.encode("request", ServerRequest(0, 0, 0, tuple((1.0, 1.0) for _ in range(4000))), tick=1)
    assert exc.value.reason == "too-large"


def test_a_reply_carries_a_strategy_s_fields_and_one_without_them_is_read_as_none():
    reply = ServerReply(3, 2, True, None, (4, 5), None, {"sector": 2, "why": "east", "w": 0.5, "new": True})
    back = codec.decode("reply", codec.encode("reply", reply, deliver_tick=11))
    assert codec.as_message(ServerReply, back) == reply
    body = msgpack.unpackb(codec.encode("reply", ServerReply(3, 2, True), deliver_tick=11))
    del body["fields"]  # as a recorded trace or an older peer has it
    assert codec.decode("reply", msgpack.packb(body))["fields"] == {}
    for bad in ({"k" * 33: 1}, {"x": "t" * 33}, {"x": [1]}, {"x": float("nan")}, {str(i): i for i in range(9)}):
        with pytest.raises(codec.ProtocolError):
            codec.decode("reply", codec.encode("reply", ServerReply(3, 2, True, fields=bad), deliver_tick=11))
