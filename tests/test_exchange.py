"""The exchange rules between the cores, directly (both harnesses call these)."""

from protocol.exchange import FaultSchedule, arrival_tick, crash_set, in_robot_order, lost_reply_tick, reply_due_tick
from protocol.scenario import Scenario


def test_a_request_reaches_the_server_late_by_its_link_delay_and_is_answered_the_tick_after():
    assert arrival_tick(10, 0) == 10 and arrival_tick(10, 3) == 13
    assert reply_due_tick(13) == 14 and reply_due_tick(13, 2) == 16
    assert lost_reply_tick(13) == reply_due_tick(13)  # a loss is noticed when the reply was due


def test_robots_are_served_in_id_order_whatever_the_arrival():
    arrived = [(5, "e"), (0, "a"), (3, "c")]
    assert in_robot_order(arrived, lambda m: m[0]) == [(0, "a"), (3, "c"), (5, "e")]


def test_the_fault_schedule_in_ticks():
    sc = Scenario(robots=6, seed=4).with_overrides(
        **{
            "faults.crash_robots": 2,
            "faults.crash_at_s": 100.0,
            "faults.crash_restart_s": 50.0,
            "faults.server_down_at_s": 200.0,
            "faults.server_down_s": 10.0,
        }
    )
    s = FaultSchedule.of(sc)
    assert s.crashed == tuple(crash_set(sc)) and len(s.crashed) == 2
    assert (s.crash_tick, s.restart_tick) == (1600, 2400)
    assert not s.server_down(3199) and s.server_down(3200) and s.server_down(3359)
    assert not s.server_down(3360)


def test_no_faults_no_schedule():
    s = FaultSchedule.of(Scenario())
    assert s.crashed == () and s.crash_tick is None and s.restart_tick is None
    assert not any(s.server_down(t) for t in range(0, 10**5, 997))


def test_a_crash_without_restart_never_comes_back():
    sc = Scenario(robots=4).with_overrides(**{"faults.crash_robots": 1, "faults.crash_restart_s": -1.0})
    assert FaultSchedule.of(sc).restart_tick is None
