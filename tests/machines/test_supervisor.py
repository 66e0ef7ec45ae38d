"""The launcher's decisions, without processes: exits and time in, starts out."""

from deploy.supervisor import MEMORY_EXIT, SERVER, Spawn, StartGate, Supervisor, robot_name, robot_of


def test_names_say_which_child():
    assert robot_name(7) == "robot-7" and robot_of("robot-7") == 7 and robot_of(SERVER) is None


def test_a_robot_that_exits_is_restarted_after_the_delay_only_when_asked():
    s = Supervisor(restart=True, delay_s=1.0)
    s.exited("robot-2", -9, now=10.0)
    assert s.due(10.5, world_running=True) == []
    assert s.due(11.0, world_running=True) == [Spawn("robot-2")]
    assert s.due(12.0, world_running=True) == []  # once
    assert s.spawned("robot-2", 11.0) == 1 and s.events[-1] == (11.0, "restarted robot 2")
    off = Supervisor(restart=False, delay_s=0.0)
    off.exited("robot-2", 1, now=0.0)
    assert off.due(1e9, world_running=True) == [] and off.events == [(0.0, "robot 2 exited with code 1")]


def test_a_robot_over_its_memory_cap_is_reported():
    s = Supervisor(restart=False, delay_s=0.0)
    s.exited("robot-1", MEMORY_EXIT, now=0.0)
    assert s.memory_errors == [1] and "memory cap" in s.events[-1][1]


def test_what_the_fault_schedule_kills_it_brings_back_itself():
    s = Supervisor(restart=True, delay_s=0.0)
    s.robots_injected.add(3)
    s.supervise_server = False
    s.exited("robot-3", -9, now=0.0)
    s.exited(SERVER, -9, now=0.0)
    assert s.due(1e9, world_running=True) == []


def test_a_server_is_restarted_only_while_the_world_runs():
    s = Supervisor(restart=False, delay_s=0.5)
    s.exited(SERVER, 1, now=0.0)
    assert s.due(1.0, world_running=False) == []
    assert s.due(1.0, world_running=True) == [Spawn(SERVER)]
    s.spawned(SERVER, 1.0)
    assert s.restarts[SERVER] == 1 and s.events[-1] == (1.0, "restarted server")


def test_robots_start_a_few_ahead_of_those_up_and_the_rest_after_a_stall():
    g = StartGate(starting_max=2, stall_s=30.0, now=0.0)
    assert not g.must_wait(0) and not g.must_wait(1)
    assert g.must_wait(2) and not g.ready(2, up=0, now=1.0)
    assert g.ready(2, up=1, now=2.0)  # one came up: room for one more
    assert g.must_wait(3) and not g.ready(3, up=1, now=31.0)
    assert g.ready(3, up=1, now=32.5) and g.stalled == 1  # nobody came up for 30 s
    assert g.held == 2
