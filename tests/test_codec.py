"""The wire format on its own: every kind round-trips, and bad input is a typed error."""

import msgpack
import pytest

from protocol import codec
from protocol.messages import Command, Observation, ServerReply, ServerRequest

GOOD = {
    "wake": (Observation(3, 10, 1.5, -2.0, 0.5, True, False), {"sent_tick": 10}),
    "cmd": (Command((1.0, 2.0), 20, 0.1, True, "search"),
            {"robot_id": 3, "boot_id": 7, "tick": 10, "request_tick": -1, "trips": 2,
             "queue_fill": 4, "self_woken": True}),
    "request": (ServerRequest(3, 7, 2, ((1.0, 1.0), (2.0, 2.0)), None, False, True),
                {"tick": 10}),
    "reply": (ServerReply(3, 2, True, None, (4, 5)), {"deliver_tick": 11}),
    "tick_end": ({"tick": 10, "time_s": 0.625, "requests": [[3, True, 7], [5, False, -1]]}, {}),
    "truth_query": ({"robot_ids": [0, 3, 4095]}, {}),
    "truth": ({"tick": 10, "robots": [[0, 0.1, -0.2, True, True], [3, 5.0, 5.0, False, True]]},
              {}),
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
    ("truth_query", _raw("truth_query", robot_ids=[0, "one"]), "wrong-type"),
    ("truth_query", _raw("truth_query", robot_ids=[-1]), "out-of-range"),
    ("truth_query", _raw("truth_query", robot_ids=list(range(codec.MAX_ROBOTS + 1))),
     "wrong-type"),
    ("truth_query", b"\x00" * 20_000, "oversized"),
    ("truth", _raw("truth", tick=1, robots=[[0, 0.0, 0.0, True]]), "wrong-type"),
    ("truth", _raw("truth", tick=1, robots=[[0, float("nan"), 0.0, True, True]]),
     "out-of-range"),
    ("truth", _raw("truth", tick=1, robots=[[0, 0.0, 0.0, 1, True]]), "wrong-type"),
    ("tick_end", _raw("tick_end", tick=1, time_s=0.0, requests=[[0, True]]), "wrong-type"),
    ("cmd", _raw("cmd", robot_id=True), "wrong-type"),
]


@pytest.mark.parametrize(("kind", "payload", "reason"), BAD)
def test_bad_input_is_a_typed_error(kind, payload, reason):
    with pytest.raises(codec.ProtocolError) as exc:
        codec.decode(kind, payload)
    assert exc.value.reason == reason


def test_a_message_over_its_cap_is_not_encoded():
    rows = [[i, 1.0, 1.0, True, True] for i in range(codec.MAX_ROBOTS)]
    codec.encode("truth", {"tick": 1, "robots": rows})  # the largest run fits
    with pytest.raises(codec.ProtocolError) as exc:
        codec.encode("request", ServerRequest(0, 0, 0, tuple((1.0, 1.0)
                                                             for _ in range(2000))), tick=1)
    assert exc.value.reason == "oversized"
