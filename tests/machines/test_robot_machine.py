"""The robot node's state machine, without a network: wakes and replies in, answers out."""

import pytest

from protocol import codec
from protocol.actions import Publish, Query
from protocol.keys import Keys
from protocol.messages import Observation, ServerReply
from protocol.scenario import Scenario
from protocol.timing import Clock
from robot_agent.machine import RobotMachine

KEYS = Keys("t")
SC = Scenario(algorithm="gcfa", robots=2, seed=3)


def machine(clock=Clock.LOCKSTEP, scenario=SC) -> RobotMachine:
    return RobotMachine(scenario, KEYS, robot_id=1, boot_id=77, server_timeout_s=1.0, clock=clock)


def wake(tick, rid=1, in_nest=True) -> bytes:
    obs = Observation(robot_id=rid, tick=tick, x=0.0, y=0.0, heading=0.0, in_nest=in_nest, carrying=False)
    return codec.encode("wake", obs, sent_tick=tick)


def reply(deliver_tick, block=(3, 3)) -> bytes:
    return codec.encode("reply", ServerReply(1, 0, True, block=block), deliver_tick=deliver_tick)


def first_request(m: RobotMachine) -> list:
    """A GCFA brain in the nest at time 0 asks for a block."""
    return m.answer(m.valid_wake(wake(0)), self_woken=False)


def cmd_of(actions) -> dict:
    [pub] = [a for a in actions if isinstance(a, Publish)]
    assert pub.key == KEYS.cmd(1)
    return codec.decode("cmd", pub.payload)


def test_lockstep_the_request_goes_before_the_answer_and_its_reply_comes_with_the_next_wake():
    m = machine()
    actions = first_request(m)
    assert [type(a) for a in actions] == [Query, Publish] and actions[0].key == KEYS.upload(1)
    assert codec.decode("request", actions[0].payload)["tick"] == 0
    assert cmd_of(actions)["request_tick"] == 0 and cmd_of(actions)["boot_id"] == 77
    assert not m.awaiting_reply(0) and m.awaiting_reply(1)
    assert m.took(m.outstanding, m.reply_ok(reply(1)))
    assert m.outstanding is None and m.stash[0] == 1
    m.answer(m.valid_wake(wake(1)), self_woken=False)  # the reply reaches the brain here
    assert m.stash is None and m.counters["server_lost"] == 0 and m.counters["requests"] == 1


def test_paced_the_answer_goes_first_and_the_world_need_not_wake_the_brain_meanwhile():
    m = machine(Clock.PACED)
    actions = first_request(m)
    assert [type(a) for a in actions] == [Publish, Query]
    assert cmd_of(actions)["wake_tick"] >= m.reply_wait_ticks
    assert not m.awaiting_reply(100)  # paced: the reply wakes the brain, never waited for
    request = m.outstanding
    assert m.took(request, m.reply_ok(reply(1)))
    w = m.reply_wake()
    assert w["tick"] == 1 and not w["arrived"] and not w["delivered"]
    assert cmd_of(m.answer(w, self_woken=True))["self_woken"]


def test_no_answer_by_the_timeout_is_server_lost_when_the_reply_was_due():
    m = machine()
    first_request(m)
    assert m.took(m.outstanding, m.reply_error("Timeout"))
    assert m.stash == (1, None)
    m.answer(m.valid_wake(wake(1)), self_woken=False)
    assert m.counters["server_lost"] == 1


def test_a_refusal_reaches_the_brain_at_once():
    m = machine()
    first_request(m)
    due, refused = m.reply_error("stale: request of robot 1 stamped tick 0")
    assert due == 0 and not refused.acked and refused.error.startswith("stale")


def test_a_request_lost_on_its_link_is_noticed_when_its_reply_was_due():
    m = machine(scenario=SC.with_overrides(**{"faults.uploads_loss": 1.0}))
    actions = first_request(m)
    assert [type(a) for a in actions] == [Publish]  # nothing is sent
    assert cmd_of(actions)["request_tick"] == -1 and not m.outstanding.sent
    assert not m.awaiting_reply(5)
    m.answer(m.valid_wake(wake(1)), self_woken=False)
    assert m.counters["server_lost"] == 1 and m.links.counters["uploads.lost"] >= 1


def test_only_the_request_out_is_answered_and_a_malformed_reply_ends_nothing():
    m = machine()
    first_request(m)
    request = m.outstanding
    assert m.reply_ok(b"\x93junk") is None and m.counters["rejected"] == 1
    assert not m.took(request, None) and m.outstanding is request
    assert m.took(request, m.reply_ok(reply(1)))
    assert not m.took(request, m.reply_ok(reply(1)))  # a second reply changes nothing


@pytest.mark.parametrize(
    "payload", [wake(0, rid=0), b"", b"\xff" * 40, codec.encode("tick_done", {"tick": 1, "handled": 0})]
)
def test_a_wake_that_is_not_this_robot_s_is_counted_and_dropped(payload):
    m = machine()
    assert m.valid_wake(payload) is None and m.counters["rejected"] == 1
    assert m.last_wake is None


def test_the_report_names_the_process():
    m = machine()
    first_request(m)
    r = m.report()
    assert (r["robot_id"], r["boot_id"], r["requests"]) == (1, 77, 1)
