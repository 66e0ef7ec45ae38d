"""The conductor: the lockstep tick written once, and every executor carrying out all of it.

The in-process engine and the world node both run ``protocol.conductor``; what the
lockstep deployment then gives equal to the in-process record is checked against real
processes in tests/test_distributed.py and tests/test_faults.py. Here, fast: the order
a run's ticks were conducted in, faults and the time limit included, on the committed
behaviour records' scenarios."""

import pytest

from experiments.engine import Trial
from protocol.conductor import (
    INSTRUCTIONS,
    Answered,
    Apply,
    Conductor,
    Crash,
    Fail,
    Finish,
    Restart,
    Serve,
    Served,
    ServerDown,
    ServerUp,
    Step,
    TickBegins,
    Wake,
)
from protocol.exchange import FaultSchedule
from protocol.scenario import Scenario
from world.node import WorldNode

from script_loader import script

FAULTY = Scenario(robots=6, arena_m=7.0, resources=12, seed=4, time_limit_s=600.0).with_overrides(
    **{
        "faults.crash_robots": 2,
        "faults.crash_at_s": 100.0,
        "faults.crash_restart_s": 50.0,
        "faults.server_down_at_s": 200.0,
        "faults.server_down_s": 100.0,
    }
)


def test_every_executor_carries_out_every_instruction():
    for executor in (Trial, WorldNode):
        assert set(executor.EXECUTES) == set(INSTRUCTIONS), executor
        assert all(callable(getattr(executor, name)) for name in executor.EXECUTES.values())


def conducted(scenario: Scenario) -> tuple[list, dict]:
    """The run in process, with every event the conductor took and what it gave back."""
    trial = Trial(scenario)
    log, handle = [], trial.conductor.handle

    def logged(event):
        out = handle(event)
        log.append((event, list(out)))  # (the executor extends the list it got)
        return out

    trial.conductor.handle = logged
    while not trial.finished:
        trial.tick()
    return log, trial.record(0.0)


def ticks_of(log: list) -> list[list]:
    """The instructions of each tick, in the order given."""
    ticks = []
    for event, out in log:
        if isinstance(event, TickBegins):
            ticks.append([])
        ticks[-1] += out
    return ticks


def check_grammar(scenario: Scenario, log: list, record: dict) -> None:
    s, dt = FaultSchedule.of(scenario), scenario.params.world.tick_s
    ticks = ticks_of(log)
    assert len(ticks) == round(record["sim_time_s"] / dt) + 1  # 0 .. the last, answered too
    for t, steps in enumerate(ticks):
        kinds = [type(x) for x in steps]
        faults = [ServerDown] * (t == s.down_from) + [ServerUp] * (t == s.down_until)
        ends = [Crash] * (t == s.crash_tick) + [Restart] * (t == s.restart_tick)
        last = Finish if t == len(ticks) - 1 else Step
        assert kinds == [*faults, Wake, Apply, Serve, *ends, last], (t, kinds)
        assert all(x.tick == t for x in steps if hasattr(x, "tick"))
        apply = steps[len(faults) + 1]
        assert list(apply.robots) == sorted(apply.robots)  # robot-id order


def test_a_faulty_run_is_conducted_tick_by_tick_with_each_fault_on_its_tick():
    log, record = conducted(FAULTY)
    check_grammar(FAULTY, log, record)
    kinds = [type(x) for _, out in log for x in out]
    assert kinds.count(Crash) == kinds.count(Restart) == kinds.count(ServerDown) == kinds.count(ServerUp) == 1
    assert record["counters"]["crashes"] == record["counters"]["restarts"] == 2


@pytest.mark.parametrize("index", [0, 7, 18])  # a built-in of each kind, and the chaos trial
def test_the_committed_records_scenarios_are_conducted_as_the_grammar_says(index):
    scenario = script("behaviour_records").scenarios()[index]
    log, record = conducted(scenario)
    check_grammar(scenario, log, record)


def test_the_time_limit_and_a_finished_swarm_end_the_run_where_they_should():
    def kinds(steps):  # (Step() == Finish(): both are the empty tuple, so the types are compared)
        return [type(x) for x in steps]

    c = Conductor(Scenario(time_limit_s=1.0))  # 16 ticks
    assert kinds(c.handle(Served(15, done=False))) == [Step] and not c.finished
    assert kinds(c.handle(Served(16, done=False))) == [Finish] and c.finished
    c = Conductor(Scenario(time_limit_s=1.0))
    assert kinds(c.handle(Served(3, done=True))) == [Finish]
    steps = c.handle(Answered(3, (2, 0, 1)))
    assert kinds(steps) == [Apply, Serve] and steps[0] == Apply(3, (0, 1, 2))
    steps = c.handle(Answered(4, (0, 2), failed=(1,)))
    assert kinds(steps) == [Fail, Apply, Serve] and steps[0] == Fail(4, 1) and c.failed == {1}
    assert kinds(c.handle(Served(4, done=False))) == [Finish]  # the failure policy: stop
    go_on = Conductor(Scenario(time_limit_s=1.0).with_overrides(**{"faults.brain_fault": "go-on"}))
    go_on.handle(Answered(4, (0, 2), failed=(1,)))
    assert kinds(go_on.handle(Served(4, done=False))) == [Step]
