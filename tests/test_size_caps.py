"""Each key's size cap holds below Python: through a real router configured as every run's
is, from a client that sets no limits of its own (as a stranger's would), a message of its
key's cap reaches the node's callback and one byte more never does (Zenoh's
low_pass_filter counts payload and attachment bytes). Each cap is its kind's in the codec,
but an upload request's, which leaves the server room to answer a request too large."""

import json
import threading
import time

import pytest
import zenoh

from protocol.codec import MAX_BYTES
from protocol.security import SIZE_CAPS
from protocol.session import config, free_port

RUN = "swarm/t"


@pytest.fixture(scope="module")
def sessions():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(config("router", listen=[endpoint]))
    bare = zenoh.Config()  # no filter of its own: only the router's stand in its way
    bare.insert_json5("mode", '"client"')
    bare.insert_json5("connect/endpoints", json.dumps([endpoint]))
    bare.insert_json5("scouting/multicast/enabled", "false")
    sender = zenoh.open(bare)
    receiver = zenoh.open(config("client", connect=[endpoint]))
    yield sender, receiver
    for s in (receiver, sender, router):
        s.close()


def _key(pattern: str) -> str:
    return f"{RUN}/{pattern.replace('*', '3')}"


def _put_sizes(sender, receiver, key, sizes):
    got, done = [], threading.Event()
    sub = receiver.declare_subscriber(key, lambda s: got.append(len(s.payload.to_bytes())))
    end = receiver.declare_subscriber(f"{key}/end", lambda s: done.set())
    time.sleep(0.3)
    # BLOCK: a full transmit queue on a loaded machine must not drop a message the cap lets by
    block = zenoh.CongestionControl.BLOCK
    for n in sizes:
        sender.put(key, b"\0" * n, congestion_control=block)
    sender.put(f"{key}/end", b"", congestion_control=block)  # after the others on the same link
    done.wait(5.0)
    time.sleep(0.1)
    sub.undeclare()
    end.undeclare()
    return got


def _query_sizes(sender, receiver, key, sizes):
    got = []

    def answer(q):
        got.append(len(q.payload.to_bytes()) if q.payload is not None else 0)
        q.reply(q.key_expr, b"ok")

    qa = receiver.declare_queryable(key, answer)
    time.sleep(0.3)
    for n in sizes:
        list(sender.get(key, payload=b"\0" * n, timeout=2.0))
    qa.undeclare()
    return got


def _reply_sizes(sender, receiver, key, sizes):
    """The sender answers the receiver's queries: replies of the sizes asked."""
    qa = sender.declare_queryable(key, lambda q: q.reply(q.key_expr, b"\0" * int(q.payload.to_bytes())))
    time.sleep(0.3)
    got = []
    for n in sizes:
        for r in receiver.get(key, payload=str(n).encode(), timeout=2.0):
            if r.ok is not None:
                got.append(len(r.ok.payload.to_bytes()))
    qa.undeclare()
    return got


SEND = {"put": _put_sizes, "query": _query_sizes, "reply": _reply_sizes}


@pytest.mark.distributed
@pytest.mark.parametrize("pattern, messages, kind, cap", SIZE_CAPS, ids=[f"{k}-{m[0]}" for _, m, k, _ in SIZE_CAPS])
def test_a_message_one_byte_over_its_keys_cap_never_reaches_python(sessions, pattern, messages, kind, cap):
    assert cap == MAX_BYTES[kind] or (kind == "request" and cap > MAX_BYTES[kind])
    [message] = messages
    got = SEND[message](*sessions, _key(pattern), [cap, cap + 1, cap - 1])
    assert sorted(got) == [cap - 1, cap]
