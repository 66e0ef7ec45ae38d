"""The world node's state machine, without a network: events in, actions out."""

import pytest

from protocol import codec
from protocol.keys import Keys
from protocol.messages import Command
from protocol.scenario import Scenario
from protocol.timing import REWAKE_S, Clock
from world.core import NEVER
from world.events import CmdArrived, RobotToken, ServerToken
from world.machine import WorldMachine

KEYS = Keys("t")


def machine(clock=Clock.LOCKSTEP, robots=3) -> WorldMachine:
    return WorldMachine(Scenario(robots=robots, seed=1, time_limit_s=60.0), KEYS, clock)


def up(m: WorldMachine, boots=(10, 11, 12)) -> None:
    for rid, boot in enumerate(boots):
        m.handle(RobotToken(KEYS.alive_robot(rid, boot), True), 0.0)
    m.handle(ServerToken(True), 0.0)


def answer(rid, boot, tick, target=(0.5, 0.5), self_woken=False, request_tick=-1, robot_id=None) -> CmdArrived:
    payload = codec.encode(
        "cmd",
        Command(target, tick + 1),
        robot_id=rid if robot_id is None else robot_id,
        boot_id=boot,
        tick=tick,
        request_tick=request_tick,
        trips=0,
        queue_fill=0,
        self_woken=self_woken,
    )
    return CmdArrived(KEYS.cmd(rid), payload, 0.0)


def test_the_swarm_is_up_once_every_robot_and_the_server_are():
    m = machine()
    assert not m.swarm_up and m.missing() == [0, 1, 2]
    up(m)
    assert m.swarm_up and m.boots == {0: 10, 1: 11, 2: 12}


def test_a_second_token_for_a_robot_waits_and_is_taken_up_when_the_bound_one_goes():
    m = machine()
    up(m)
    m.start()
    m.handle(RobotToken(KEYS.alive_robot(1, 99), True), 0.0)
    assert m.boots[1] == 11 and m.counters["rejected.alive.duplicate"] == 1
    m.handle(RobotToken(KEYS.alive_robot(1, 99), False), 0.0)  # withdrawn: changes nothing
    assert m.boots[1] == 11 and m.waiting[1] == []
    m.handle(RobotToken(KEYS.alive_robot(1, 98), True), 0.0)
    m.handle(RobotToken(KEYS.alive_robot(1, 11), False), 0.0)  # the bound one goes: a death
    assert m.counters["deaths"] == 1 and m.boots[1] == 98 and m.counters["revives"] == 1
    assert bool(m.world.alive[1])


def test_waiting_tokens_are_bounded():
    m = machine()
    up(m)
    for boot in range(100, 120):
        m.handle(RobotToken(KEYS.alive_robot(0, boot), True), 0.0)
    assert len(m.waiting[0]) == 4 and m.counters["rejected.alive.duplicate"] == 20


@pytest.mark.parametrize("key", ["swarm/t/alive/robot/x/1", "swarm/t/alive/robot/7/1", "swarm/t/alive/robot/0/-1", "x"])
def test_a_token_naming_no_robot_of_this_run_is_counted(key):
    m = machine()
    m.handle(RobotToken(key, True), 0.0)
    assert m.boots == {} and m.counters["rejected.alive"] == 1


def test_a_link_lost_before_the_clock_is_no_death():
    m = machine()
    up(m)
    m.handle(RobotToken(KEYS.alive_robot(2, 12), False), 0.0)
    assert m.counters["startup_drops"] == 1 and m.counters["deaths"] == 0 and 2 not in m.boots


def test_wakes_go_to_bound_robots_and_a_lockstep_tick_collects_their_answers():
    m = machine()
    up(m, boots=(10, 11))  # robot 2 has no process: not woken
    m.handle(RobotToken(KEYS.alive_robot(2, 12), True), 0.0)
    m.handle(RobotToken(KEYS.alive_robot(2, 12), False), 0.0)
    obs = m.start()
    wakes = m.wake(obs, now=1.0)
    assert set(wakes) == {r for r in obs if r != 2}
    assert all(w.key == KEYS.wake(r) for r, w in wakes.items())
    assert all(m.world.wake_tick[r] == NEVER for r in wakes)
    answers = {}
    for rid in wakes:
        m.handle(answer(rid, m.boots[rid], 0), 1.002, answers)
    assert set(answers) == set(wakes) and m.waiting_for(set(wakes), answers) == set()
    assert m.latencies.values and m.counters["cmds"] == len(wakes)


def test_a_silent_brain_is_stalled_and_not_woken_again_until_it_answers():
    m = machine()
    up(m)
    woken = set(m.wake(m.start(), 0.0))
    rid = min(woken)
    m.stall({rid})
    assert m.counters["stalls"] == 1 and m.world.wake_tick[rid] == NEVER and not m.world.sense[rid]
    m.handle(answer(rid, m.boots[rid], 0), 0.5)  # late: it applies at once
    assert m.world.wake_tick[rid] == 1


@pytest.mark.parametrize("clock", list(Clock))
def test_a_brain_unheard_for_long_is_woken_again_once_and_its_late_answer_still_applies(clock):
    m = machine(clock)
    up(m)
    woken = set(m.wake(m.start(), 0.0))
    rid = min(woken)
    for r in woken - {rid}:
        m.handle(answer(r, m.boots[r], 0), 0.1)
    m.rewake_overdue(REWAKE_S - 0.1)  # not yet
    assert m.counters["rewakes"] == 0 and m.world.wake_tick[rid] == NEVER
    m.rewake_overdue(REWAKE_S + 0.1)  # its wake (or its answer) was lost on the way
    m.rewake_overdue(REWAKE_S + 0.2)  # once, until the new wake goes out
    assert m.counters["rewakes"] == 1 and m.world.wake_tick[rid] == m.world.tick + 1
    m.handle(answer(rid, m.boots[rid], 0), REWAKE_S + 0.3)  # the first wake's answer, late
    assert m.counters["cmds"] == len(woken) and m.world.wake_tick[rid] == 1


@pytest.mark.parametrize(
    "event, reason",
    [
        (answer(0, 999, 0), "impostor"),  # not the bound boot
        (answer(0, 10, 0, robot_id=1), "impostor"),  # robot 1's answer on robot 0's key
        (answer(0, 10, 5), "future"),
        (answer(0, 10, 0, target=(1e3, 0.0)), "out-of-arena"),
        (answer(0, 10, 0, self_woken=True), "self-woken"),  # lockstep: no such thing
        (CmdArrived(KEYS.cmd(0), b"\xc1garbage", 0.0), "malformed"),
        (CmdArrived("swarm/t/robot/zz/cmd", b"", 0.0), "key"),
    ],
)
def test_a_bad_answer_is_counted_by_reason_and_changes_nothing(event, reason):
    m = machine()
    up(m)
    m.wake(m.start(), 0.0)
    before = m.world.wake_tick.copy()
    answers = {}
    m.handle(event, 0.0, answers)
    assert answers == {} and m.counters["rejected.cmd"] == 1
    assert m.counters[f"rejected.cmd.{reason}"] == 1, dict(m.counters)
    assert (m.world.wake_tick == before).all()


def test_a_second_answer_to_one_wake_is_a_duplicate():
    m = machine()
    up(m)
    m.wake(m.start(), 0.0)
    m.handle(answer(0, 10, 0), 0.0, {})
    m.handle(answer(0, 10, 0), 0.0, {})
    assert m.counters["rejected.cmd.duplicate"] == 1


def test_an_announced_request_is_told_to_the_server_at_its_tick_end():
    m = machine()
    up(m)
    woken = m.wake(m.start(), 0.0)
    answers = {}
    for rid in sorted(woken, reverse=True):
        m.handle(answer(rid, m.boots[rid], 0, request_tick=0), 0.0, answers)
    assert m.requesters(0) == sorted(woken) and m.requesters(0) == []
    end = codec.decode("tick_end", m.end_of_tick(0, sorted(woken)))
    assert [row[0] for row in end["requests"]] == sorted(woken)
    assert all(row[2] == m.boots[row[0]] for row in end["requests"])
    assert m.tick_done(codec.encode("tick_done", {"tick": 0, "handled": 1}), 0)
    assert not m.tick_done(b"junk", 0) and m.counters["rejected.tick_done"] == 1


def test_paced_a_self_woken_answer_waits_for_its_tick():
    m = machine(Clock.PACED)
    up(m)
    m.wake(m.start(), 0.0)
    m.handle(answer(0, 10, 3, target=(1.0, 1.0), self_woken=True), 0.0)
    assert 0 in m.parked and m.counters["cmds_self_woken"] == 1
    for _ in range(3):
        m.world.step()
        m.apply_parked()
    assert 0 not in m.parked and m.world.wake_tick[0] == 4


def test_truth_names_each_robot_with_its_bound_boot_and_refuses_unknown_ones():
    m = machine()
    up(m)
    rows = codec.decode("truth", m.truth(codec.encode("truth_query", {"robot_ids": [2, 0], "cells": []})))["robots"]
    assert [(r[0], r[5], r[6], r[7]) for r in rows] == [(2, 12, 0, ()), (0, 10, 0, ())]
    with pytest.raises(codec.ProtocolError):
        m.truth(codec.encode("truth_query", {"robot_ids": [5], "cells": []}))
    with pytest.raises(codec.ProtocolError):
        m.truth(b"")
    assert m.counters["rejected.truth"] == 2


def test_telemetry_and_the_record_say_what_happened():
    m = machine()
    up(m)
    m.wake(m.start(), 0.0)
    m.kill(1, "died")
    t = codec.decode("telemetry", m.telemetry(now=1.0, wall_s=1.0).payload)
    assert t["tick_s"] == m.dt and [1] == [e[2] for e in t["events"] if e[1] == "died"]
    assert m.events == []  # handed over once
    rec = m.record(wall_s=1.0)
    assert rec["harness"] == "distributed-lockstep" and rec["bound_boots"] == [[0, 10], [1, 11], [2, 12]]
    assert rec["counters"]["silent_robots"] == 2 and not rec["counters"]["conserved"]


def test_truth_says_when_a_body_last_stood_in_each_cell_asked_and_which_nest_visit_it_is_on():
    m = machine(robots=1)
    w = m.world
    grid_n = w.trails.grid.n
    start = int(w.trails.cell[0])
    w.command(0, Command((3.0, 3.0), 10**6))
    for _ in range(400):  # out of the nest and away: from the start cell towards (3, 3)
        w.step()
    w.trails.last_in(0, ())  # (takes the kept ticks in)
    now = int(w.trails.cell[0])
    far = (grid_n - 1) * grid_n  # the corner cell at (+x, -y): never on its way
    query = codec.encode("truth_query", {"robot_ids": [0], "cells": [[0, [start, now, far]]]})
    [row] = codec.decode("truth", m.truth(query))["robots"]
    left_start, here, never = row[7]
    assert 0 < left_start < w.tick and here == w.tick and never == -1
    w.command(0, Command((0.0, 0.0), 10**6))
    while not w.in_nest[0]:
        w.step()
    assert w.nest_visits[0] == 1 and w.nest_truth(0).visit == 1
    w.revive(0)  # a reboot: the new boot's uploads may name none of the old one's places
    assert w.nest_truth(0, (start,)).passed[start] in (-1, w.tick)
