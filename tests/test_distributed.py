"""The distributed emulation, with real processes and real Zenoh sessions on loopback."""

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import msgpack
import psutil
import pytest
import zenoh

from deploy.launcher import Launcher
from deploy.run import run_deployment
from experiments.engine import run_trial
from protocol import codec
from protocol.keys import Keys
from protocol.messages import Command, ServerRequest
from protocol.record import behaviour
from protocol.scenario import Scenario, load_scenario
from protocol.security import OBSERVER
from protocol.session import config

pytestmark = pytest.mark.distributed  # real processes, real Zenoh sessions

SMALL = Scenario(robots=4, arena_m=6.0, resources=6)
# A lockstep tick that gives up on a brain (a stall) changes the run; on a loaded machine
# (tests side by side) a brain can be starved past the default 2 s. Equality is what these
# tests check, not the deadline.
LOCKSTEP_EQUALITY_DEADLINE_S = 30.0


def leftovers(run: str) -> list[int]:
    found = []
    for p in psutil.process_iter(["cmdline"]):
        if run in " ".join(p.info["cmdline"] or []):
            found.append(p.pid)
    return found


def deploy(scenario, on_tick=None, **kw):
    launcher = Launcher(scenario, **kw)
    record = run_deployment(launcher, on_tick=on_tick, callback_errors="raise")
    assert leftovers(launcher.run) == []
    return launcher, record


def test_forage_up_runs_one_process_per_robot_and_leaves_nothing(root):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "forage",
            "up",
            "--robots",
            "8",
            "--arena",
            "8",
            "--resources",
            "12",
            "--clock",
            "lockstep",
            "--no-dash",
            "--json",
        ],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    record = json.loads(out.stdout)
    assert record["collected"] == 12 and not record["censored"]
    pids = record["processes"]["robot_pids_seen"]
    assert len(set(pids)) == 8 and all(psutil.pid_exists(p) is False for p in pids)
    assert leftovers(record["run"]) == []
    assert record["counters"]["wakes"] == record["counters"]["cmds"] > 0
    procs = record["processes"]  # every robot's memory is measured (USS in turns, then all)
    assert len(procs["robot_peak_uss_mib"]) == 8
    assert all(0 < u <= r for u, r in zip(procs["robot_peak_uss_mib"], procs["robot_peak_rss_mib"]))
    # the record is in the run directory too, as a multi-host run's is
    run_dir = Path(re.search(r"all of it in (\S+)/connect\.json", out.stderr).group(1))
    assert json.loads((run_dir / "record.json").read_text()) == record


# One lockstep deployment for each brain's messages on the wire: CPFA, GCFA with the
# spread gate phase, GCFA+ (its sweep and reservations), and the argos profile (its body,
# survey, walk and the brain's stop). Every distribution, seed and phase is the same world
# and brain code in both harnesses: the in-process behaviour records cover those.
CASES = [
    ("cpfa", "powerlaw", 1, "global", "default"),
    ("gcfa", "random", 4, "spread", "default"),
    ("gcfa_plus", "clustered", 2, "spread", "default"),
    ("cpfa", "random", 5, "global", "argos"),
]


@pytest.mark.parametrize("algorithm, distribution, seed, phase, profile", CASES)
def test_lockstep_run_gives_the_inprocess_record(algorithm, distribution, seed, phase, profile):
    sc = SMALL.replace(algorithm=algorithm, distribution=distribution, seed=seed)
    if profile == "argos":
        sc = sc.replace(preset="canonical")
    # where the time goes is the world's, sampled from its clock: GCFA's phases and the argos body's avoids
    use = algorithm == "gcfa" or profile == "argos"
    sc = sc.with_overrides(**{"search.gate_phase": phase, "world.profile": profile, "world.time_use": use})
    _, record = deploy(sc, deadline_s=LOCKSTEP_EQUALITY_DEADLINE_S)
    expected = behaviour(run_trial(sc))
    got = {k: record[k] for k in expected}
    assert got == expected
    assert ("time_use" in expected) == use
    assert record["counters"].get("stalls", 0) == 0
    # lockstep keeps no schedule and no brain wakes itself on a reply
    assert "cmds_self_woken" not in record["counters"] and "tick_lag_max_ms" not in record["counters"]
    assert "machine_busy_pct" not in record["counters"]
    assert record["robot_counters"]["reply_wakes"] == 0


def test_a_lockstep_run_of_the_two_room_world_gives_the_inprocess_record(root):
    """Obstacles are the world's: the same walls, sensing and placement in both harnesses."""
    sc = load_scenario(root / "examples" / "worlds" / "two_rooms.toml").replace(robots=8, time_limit_s=300.0)
    _, record = deploy(sc, deadline_s=LOCKSTEP_EQUALITY_DEADLINE_S)
    expected = behaviour(run_trial(sc))
    assert {k: record[k] for k in expected} == expected
    assert expected["obstacles"] and expected["collected"] > 0
    assert record["counters"].get("stalls", 0) == 0


def test_a_lockstep_run_with_a_world_hook_gives_the_inprocess_record_and_its_series(root):
    """The hook runs in the world's process at the tick's one point, from its own stream;
    the samples come from the world's clock: both equal the engine's, sample for sample."""
    sc = load_scenario(root / "examples" / "worlds" / "moving_patch.toml").replace(robots=8, time_limit_s=420.0)
    _, record = deploy(sc, deadline_s=LOCKSTEP_EQUALITY_DEADLINE_S)
    expected = behaviour(run_trial(sc))
    assert {k: record[k] for k in expected} == expected
    assert len(expected["series"]) == 15 and expected["hook_removed"] > 0 and expected["collected"] > 0
    assert expected["world_fault"] is None


def test_a_test_callback_that_raises_stops_the_run_and_fails_the_test():
    """A monitor's failure never decides a run; a test's callback is not a monitor."""

    def broken(launcher):
        raise LookupError("the callback broke")

    launcher = Launcher(Scenario(robots=2, arena_m=6.0, resources=2, seed=1))
    with pytest.raises(LookupError, match="the callback broke"):
        run_deployment(launcher, on_tick=broken, callback_errors="raise")
    assert leftovers(launcher.run) == []


def _later(sim_s, action):
    """An on_tick callback that runs ``action(launcher)`` once the run's simulated clock has
    reached ``sim_s`` (not wall time: on a loaded machine start-up alone can take seconds)."""
    state = {"done": False}

    def on_tick(launcher):
        t = launcher.sim_time()
        if not state["done"] and t is not None and t >= sim_s:
            state["done"] = True
            action(launcher)

    return on_tick


def _check_no_loss(record):
    assert record["collected"] == record["resources"]
    assert len(record["collection_times_s"]) == record["resources"]
    assert record["counters"]["conserved"]
    assert record["counters"].get("conservation_violations", 0) == 0
    server, robots = record["server"], record["robot_counters"]
    assert server["audit"] and "internal_errors" not in server["counters"]
    stored_visits = record["store"]["visits"]
    assert server["stored"] == [stored_visits, record["store"]["reservations"]]
    # every acknowledged batch is stored exactly once; a stored batch whose ack was lost is
    # still pending on its robot (or went with a killed robot's memory)
    assert robots["acked_visits"] <= stored_visits
    return stored_visits


def test_killed_and_frozen_robots_do_not_stop_the_run():
    sc = Scenario(robots=6, arena_m=6.0, resources=10, seed=4)
    niceness, threads = {}, []

    def strike(launcher):
        world, robot = (psutil.Process(c.pid) for c in (launcher.world, launcher.robots[0]))
        niceness.update(
            world=world.nice(),
            robot=robot.nice(),
            groups=[_autogroup(c.pid) for c in (launcher.world, launcher.robots[0])],
        )
        threads.extend(_thread_names(robot.pid))
        launcher.fault_actions.kill_robot(1, signal.SIGKILL)
        launcher.fault_actions.kill_robot(2, signal.SIGSTOP)

    _, record = deploy(sc, on_tick=_later(200.0, strike), robot_nice=5, starting_max=2)
    _check_no_loss(record)
    # the third robot waited for room: at most two were coming up at once (the world's count)
    assert record["processes"]["robot_starts_held"] >= 1
    assert record["processes"]["robot_starts_stalled"] == 0
    assert record["counters"]["deaths"] >= 2  # SIGSTOP: seen dead when its lease ran out
    assert record["processes"]["robot_restarts"] == 0
    assert niceness["robot"] == min(19, niceness["world"] + 5)  # yields to the world
    world_group, robot_group = niceness["groups"]
    if robot_group is not None:  # Linux's autogroup: nice counts within a session's group,
        assert robot_group != world_group  # and each node has a session of its own
        assert robot_group.endswith(" nice 5") and world_group.endswith(" nice 0")
    if sys.platform.startswith("linux"):  # its one link has one receive thread (RUNTIME)
        assert sum(name.startswith("rx-") for name in threads) == 1, threads


def _autogroup(pid: int) -> str | None:
    """The process's scheduling group and its nice ("/autogroup-7 nice 5"), if any."""
    try:
        with open(f"/proc/{pid}/autogroup") as f:
            return f.read().strip()
    except OSError:
        return None


def _thread_names(pid: int) -> list[str]:
    names = []
    for task in psutil.Process(pid).threads():
        try:
            with open(f"/proc/{pid}/task/{task.id}/comm") as f:
                names.append(f.read().strip())
        except OSError:
            pass
    return names


def test_a_killed_robot_is_restarted_in_place():
    # long enough (~730 simulated s, killed at 150 s) that a restarted process is up before the end
    sc = Scenario(robots=4, arena_m=6.0, resources=12, seed=1)
    _, record = deploy(
        sc,
        on_tick=_later(150.0, lambda launcher: launcher.fault_actions.kill_robot(0)),
        restart=True,
        restart_delay_s=0.5,
    )
    _check_no_loss(record)
    assert record["processes"]["robot_restarts"] == 1
    assert record["counters"]["revives"] == 1


@pytest.mark.parametrize("clock", ["lockstep", "paced"])
def test_server_killed_and_restarted_loses_nothing_acknowledged(clock):
    # ~750 simulated s: killed at 100 s, the server is back long before the end
    sc = Scenario(robots=6, arena_m=6.0, resources=8, seed=2)
    launcher, record = deploy(
        sc,
        on_tick=_later(100.0, lambda launcher: launcher.fault_actions.kill_server()),
        restart_delay_s=1.0,
        clock=clock,
        speed=80.0,
    )
    stored = _check_no_loss(record)
    assert record["processes"]["server_restarts"] == 1
    robots = record["robot_counters"]
    assert stored <= robots["acked_visits"] + robots["pending_visits"]  # no robot was lost
    if clock == "paced":  # every request ended in one reply wake: a reply, or none in time
        assert 0 <= robots["requests"] - robots["reply_wakes"] <= sc.robots
        _arrived(robots["reply_wakes"], record["counters"]["cmds_self_woken"], sc.robots)


def _arrived(sent: int, seen: int, robots: int) -> None:
    """Paced: of ``sent`` messages, ``seen`` arrived. The run may end with one of each
    robot's still out, and a paced wake or answer that meets a full transmit queue is
    dropped (protocol.session.congestion), as a few are on a loaded machine: 1 % allowed."""
    assert sent - robots - sent // 100 <= seen <= sent, (sent, seen)


def test_a_paced_reply_wakes_the_brain_in_its_own_process():
    """Paced, the server's reply is the event that wakes the brain: the robot answers it
    itself, and the world does not wake a brain every tick to find its reply still out.
    (The paced clock is what this tests; the lockstep cases above check its absence.)"""
    sc = Scenario(robots=4, arena_m=6.0, resources=6, seed=5, time_limit_s=400.0)
    _, paced = deploy(sc, clock="paced", speed=40.0)
    robots, world = paced["robot_counters"], paced["counters"]
    assert robots["reply_wakes"] > 0 and robots["server_lost"] == 0
    _arrived(robots["reply_wakes"], world["cmds_self_woken"], sc.robots)
    assert robots["requests"] - robots["reply_wakes"] <= sc.robots  # at most one out each
    _arrived(world["wakes"] + world["cmds_self_woken"], world["cmds"], sc.robots)  # every wake answered
    lag = paced["counters"]
    assert 0 <= lag["tick_lag_p99_ms"] <= lag["tick_lag_max_ms"] <= paced["wall_s"] * 1e3
    assert 0 < lag["machine_busy_peak_pct"] <= 100 and 0 < lag["machine_busy_pct"] <= 100


def test_a_paced_world_that_cannot_keep_its_speed_reports_how_far_behind_it_fell():
    """A paced clock asked for more than the world can do falls behind its schedule;
    the record says by how much, rather than only a wall time to divide."""
    sc = Scenario(robots=2, arena_m=6.0, resources=40, seed=3, time_limit_s=200.0)
    _, rec = deploy(sc, clock="paced", speed=20_000.0)  # 3,200 ticks due in 10 ms
    behind_ms = (rec["wall_s"] - rec["sim_time_s"] / 20_000.0) * 1e3
    assert behind_ms > 100  # (a tick takes the world ~0.1 ms here, not 3 us)
    # the last tick's lag is the run's shortfall, but for its own step and wakes
    assert 0.5 * behind_ms <= rec["counters"]["tick_lag_max_ms"] <= rec["wall_s"] * 1e3


def test_the_world_shows_the_arena_before_its_first_wake():
    """Once the swarm is up the world sends a tick-0 telemetry before it wakes anyone
    (its one-off costs then fall before the clock starts, not at tick 0)."""
    sc = Scenario(robots=2, arena_m=6.0, resources=4, time_limit_s=20.0)
    seen, opened = [], []

    def watch(launcher):  # attached as soon as the world listens, long before the swarm is up
        if not opened:
            s = zenoh.open(config("client", connect=[launcher.endpoint], auth=launcher.own_credentials(OBSERVER)))
            sub = s.declare_subscriber(
                Keys(launcher.run).telemetry,
                lambda sample: seen.append(codec.decode("telemetry", sample.payload.to_bytes())),
            )
            opened.append((s, sub))

    try:
        deploy(sc, on_tick=watch, clock="paced", speed=10.0)
    finally:
        for s, sub in opened:
            sub.undeclare()
            s.close()
    assert seen[0]["tick"] == 0 and not seen[0]["done"]
    assert seen[0]["counters"].get("wakes", 0) == 0 < seen[-1]["counters"]["wakes"]
    assert seen[-1]["done"]


# -- hostile input ----------------------------------------------------------------------------

OVERSIZED = b"\x00" * 70_000  # over every key's size cap: dropped below Python
GARBAGE = [
    b"",
    b"\xc1",
    b"\x93\x01\x02",
    msgpack.packb({"v": codec.PROTOCOL_VERSION, "k": "cmd"}),
    msgpack.packb({"v": 99, "k": "wake"}),
    OVERSIZED,
    msgpack.packb(
        {
            "v": codec.PROTOCOL_VERSION,
            "k": "cmd",
            "robot_id": "zero",
            "boot_id": 1,
            "tick": 0,
            "target": [1, 2],
            "wake_tick": 1,
            "tolerance_m": 0.1,
            "sense": True,
            "state": "x",
            "request_tick": -1,
        }
    ),
]


def _attack(launcher, errors):
    keys = Keys(launcher.run)
    with zenoh.open(config("client", connect=[launcher.endpoint])) as s:
        for payload in GARBAGE:
            s.put(keys.cmd(0), payload)  # the world listens
            s.put(keys.wake(1), payload)  # a robot listens
            wait_s = 0.5 if payload is OVERSIZED else 2.0  # no queryable sees it: no answer comes
            for key in (keys.upload(0), keys.tick, keys.truth):  # queryables
                for r in s.get(key, payload=payload, timeout=wait_s):
                    errors.append(r.err.payload.to_bytes().decode() if r.err else "ok?")
        # a robot's own boot, but an answer to no wake with a far-future tick: lockstep
        # refuses it, paced holds it until that robot's next answer replaces it
        boot = int(
            str(next(iter(s.liveliness().get(keys.alive_robot(0, "*"), timeout=2.0))).ok.key_expr).rsplit("/", 1)[1]
        )
        s.put(
            keys.cmd(0),
            codec.encode(
                "cmd",
                Command((2.0, 2.0), 1, 0.1, False, "x"),
                robot_id=0,
                boot_id=boot,
                tick=10**9,
                request_tick=-1,
                trips=0,
                queue_fill=0,
                self_woken=True,
            ),
        )
        # well-formed but hostile: an unknown robot, a robot outside the nest
        for rid in (3, 40):
            req = codec.encode("request", ServerRequest(rid, 1, 1, ((1.0, 1.0),)), tick=1)
            for r in s.get(keys.upload(rid), payload=req, timeout=3.0):
                if r.ok is not None:
                    errors.append(codec.decode("reply", r.ok.payload.to_bytes())["error"])
                else:
                    errors.append(r.err.payload.to_bytes().decode())


def test_a_robot_whose_link_drops_before_the_clock_starts_is_waited_for_not_killed(tmp_path):
    """256 processes starting on two cores once starved links past their lease before the
    clock: the world killed those robots' bodies at tick 0, and the run went on without
    them. Real liveliness tokens here, on a real router; the robots' brains are not needed
    to start the clock."""
    from protocol.session import free_port
    from world.node import WorldNode

    keys, endpoint = Keys("run-drop"), f"tcp/127.0.0.1:{free_port()}"
    progress = tmp_path / "progress.json"
    with (
        zenoh.open(config("router", listen=[endpoint])) as router,
        zenoh.open(config("client", connect=[endpoint])) as client,
    ):
        node = WorldNode(
            router,
            keys,
            Scenario(robots=2, arena_m=6.0, resources=4),
            "lockstep",
            startup_s=20.0,
            progress_path=str(progress),
        )
        try:
            live = client.liveliness()
            server = live.declare_token(keys.alive_server)
            first = live.declare_token(keys.alive_robot(0, 11))
            _until(lambda: node.inbox.qsize() == 2)  # (the world takes them up below)
            first.undeclare()  # robot 0's link lost: what its lease running out looks like
            _until(lambda: node.inbox.qsize() == 3)
            again = live.declare_token(keys.alive_robot(0, 11))  # its session back
            _until(lambda: node.inbox.qsize() == 4)
            other = live.declare_token(keys.alive_robot(1, 22))
            node.wait_for_swarm()
            assert node.machine.boots == {0: 11, 1: 22}
            assert node.world.alive.all() and node.counters["deaths"] == 0
            assert node.counters["startup_drops"] == 1 and node.machine.events == [[0, "server-up", -1]]
            # what the launcher reads to start more robots: the count before the last came up
            assert json.loads(progress.read_text()) == {"robots_up": 1, "server_up": True}
            for token in (server, again, other):
                token.undeclare()
        finally:
            node.close()


def _until(condition, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


@pytest.mark.parametrize("clock", ["paced", "lockstep"])
def test_malformed_and_hostile_messages_are_rejected_and_the_run_carries_on(clock):
    sc = Scenario(robots=4, arena_m=6.0, resources=6, seed=3, time_limit_s=400.0)  # the attack is at 20 s
    errors: list[str] = []
    # --insecure: no router rules, so this tests the nodes' own checks
    _, record = deploy(
        sc, on_tick=_later(20.0, lambda launcher: _attack(launcher, errors)), clock=clock, speed=40.0, insecure=True
    )
    # it carried on: resources came in after the attack, to the last one or to the limit
    assert record["collected"] == 6 or record["sim_time_s"] == sc.time_limit_s
    assert [t for t in record["collection_times_s"] if t > 20.0]
    reach = len(GARBAGE) - 1  # the 70 kB one is dropped below Python (the key's size cap)
    assert record["counters"]["rejected.cmd"] >= reach
    assert record["robot_counters"]["rejected"] >= reach - 1  # b"" may be dropped
    server = record["server"]["counters"]
    assert server["rejected"] >= 2 * reach
    assert any(e.startswith(("malformed", "too-large")) for e in errors)
    if clock == "paced":
        assert any(e.startswith("wrong-boot") for e in errors)  # robot 3, boot 1
    else:
        assert record["counters"]["rejected.cmd.self-woken"] == 1
        assert any(e.startswith(("stale", "unannounced")) for e in errors)
    assert any(e.startswith(("unknown-robot", "stale", "unannounced")) for e in errors)
    assert all(e != "ok?" for e in errors)
    assert len(errors) == 3 * reach + 2  # every query that reached a node got its error reply
    assert record["server"]["audit"] and "internal_errors" not in server


@pytest.mark.parametrize("clock", ["lockstep", "paced"])  # paced: it fails on a zenoh thread
def test_a_robot_over_its_memory_cap_fails_cleanly_and_is_reported(tmp_path, clock):
    sc = Scenario(robots=2, arena_m=6.0, resources=3, seed=1, time_limit_s=300.0)
    launcher = Launcher(sc, run_dir=str(tmp_path), clock=clock, speed=80.0)
    launcher.robot_argv_base = launcher.robot_argv

    def greedy(rid, restarts):
        argv = launcher.robot_argv_base(rid, restarts)
        return argv + ["--mem-mib", "192", "--fault-alloc-mib", "400"] if rid == 1 else argv

    launcher.robot_argv = greedy
    record = run_deployment(launcher)
    assert record["processes"]["memory_errors"] == [1]
    assert "memory cap of 192 MiB" in (tmp_path / "robot-1.log").read_text()
    # the run goes on to its time limit with the other robot, which reports its own counts
    assert record["sim_time_s"] == sc.time_limit_s and [what for _, what, _ in record["lives"]] == ["died"]
    assert record["lives"][0][2] == 1 and record["robot_counters"]["requests"] >= 1
    assert leftovers(launcher.run) == []


def test_a_reused_run_dir_starts_from_this_run_s_progress(tmp_path):
    """A run directory used before keeps the last run's progress file; the launcher reads
    its robots-up count to start more robots, and its time for a fault schedule."""
    (tmp_path / "progress.json").write_text(
        json.dumps({"robots_up": 99, "server_up": True, "tick": 10**6, "time_s": 1e6})
    )
    sc = Scenario(robots=3, arena_m=6.0, resources=3, seed=1, time_limit_s=200.0)
    launcher = Launcher(sc, run_dir=str(tmp_path), starting_max=1)
    record = run_deployment(launcher)
    assert record["processes"]["robot_starts_held"] == 2  # each waited for the one before
    # the stale clock neither ended the run nor cut it short: it ran its own 200 s
    assert record["sim_time_s"] == sc.time_limit_s and record["counters"]["conserved"]
    assert leftovers(launcher.run) == []


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL])  # KILL: on their own
def test_forage_up_stopped_by_a_signal_leaves_no_process(root, sig):
    proc = subprocess.Popen(
        [sys.executable, "-m", "forage", "up", "--robots", "6", "--no-dash", "--json"],
        cwd=root,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    me = psutil.Process(proc.pid)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:  # wait until the swarm is up
        kids = me.children(recursive=True)
        if sum("robot_agent" in " ".join(k.cmdline()) for k in kids) == 6:
            break
        time.sleep(0.2)
    kids = me.children(recursive=True)
    assert len(kids) >= 8  # world, server, 6 robots
    time.sleep(1.0)
    proc.send_signal(sig)
    proc.wait(timeout=30)
    gone, alive = psutil.wait_procs(kids, timeout=10)
    assert alive == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_forage_up_interrupted_once_running_prints_and_writes_the_record_of_so_far(root, tmp_path, sig):
    run_dir = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "forage", "up", "--robots", "4", "--arena", "8", "--resources", "30"]
        + ["--clock", "paced", "--speed", "20", "--json", "--run-dir", str(run_dir)],
        cwd=root,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:  # until the clock has run 100 simulated seconds
        try:
            if json.loads((run_dir / "progress.json").read_text()).get("time_s", 0) >= 100:
                break
        except (OSError, ValueError):
            pass
        time.sleep(0.2)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    record = json.loads(out)
    assert record["interrupted"] is True and record["completion_time_s"] is None
    assert 100 <= record["sim_time_s"] < record["time_limit_s"]
    assert record == json.loads((run_dir / "record.json").read_text())
    assert record["audit"]["ok"] and record["store"]["visits"] == record["audit"]["stored_visits"]
    assert f"forage up: interrupted at t = {record['sim_time_s']:,.0f} s (simulated)" in err
    assert "Traceback" not in err
