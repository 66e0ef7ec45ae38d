"""Several hosts, each with its own agent and router: three network namespaces on one
bridge (world and server on one, robots 0-3 on a second, 4-7 on a third), each host
started as its own ``forage host`` process, the routers linked by mutual TLS."""

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from deploy import namespaces
from deploy.certs import make_certs
from deploy.deployment import load_deployment
from experiments.engine import run_trial
from protocol.record import behaviour
from protocol.scenario import Scenario

# real processes, real Zenoh sessions; one worker at a time in these namespaces
pytestmark = [pytest.mark.distributed, pytest.mark.xdist_group("hosts")]

NS = ("forage-h0", "forage-h1", "forage-h2")
HUB = "10.213.78.1"
SCENARIO = Scenario(robots=8, arena_m=8.0, resources=6, seed=4)


@pytest.fixture
def hosts():
    """Three namespaces: a bridge br0 in the first (the world's host, 10.213.78.1), and a
    veth from each of the others onto it (10.213.78.2 and .3)."""
    try:
        with namespaces.bridged(NS, HUB.rsplit(".", 1)[0]):
            yield
    except namespaces.NoNamespaces as exc:
        pytest.skip(str(exc))


def deployment_file(
    tmp_path: Path, scenario: Scenario, clock: str = "lockstep", speed: float = 1.0, faults: dict | None = None
) -> Path:
    """The example deployment (deploy/three_hosts.toml) with this test's scenario, clock
    and fault plan."""
    fields = ("algorithm", "robots", "arena_m", "resources", "distribution", "seed", "time_limit_s")
    (tmp_path / "scenario.toml").write_text("".join(f"{k} = {json.dumps(getattr(scenario, k))}\n" for k in fields))
    run = f'name = "t{os.getpid()}"\nscenario = "scenario.toml"\nclock = "{clock}"\nspeed = {speed}'
    if faults:
        lines = "".join(f"{k} = {json.dumps(v)}\n" for k, v in faults.items())
        (tmp_path / "faults.toml").write_text("[faults]\n" + lines)
        run += '\nfaults = "faults.toml"'
    text = (Path(__file__).parent.parent / "deploy" / "three_hosts.toml").read_text()
    f = tmp_path / "deploy.toml"
    f.write_text(text.replace('name = "three-hosts"', run))
    make_certs(load_deployment(f))
    return f


def start_host(f: Path, host: str, ns: str, run_dir: Path) -> subprocess.Popen:
    argv = ["ip", "netns", "exec", ns, sys.executable, "-m", "forage", "host", "--deploy", str(f)]
    argv += ["--host", host, "--run-dir", str(run_dir), "--json"]
    run_dir.mkdir(parents=True, exist_ok=True)
    log = open(run_dir.parent / f"{host}.agent.log", "ab")
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=log, cwd=Path(__file__).parent.parent)


def agents_of(tmp_path, f):
    return {name: start_host(f, name, ns, tmp_path / name) for name, ns in zip(("arena", "swarm-a", "swarm-b"), NS)}


def finish(agents, timeout=600):
    out = {}
    for name, proc in agents.items():
        stdout, _ = proc.communicate(timeout=timeout)
        assert proc.returncode == 0, f"{name} exited with {proc.returncode}"
        out[name] = json.loads(stdout)
    return out


def left_behind(tmp_path: Path) -> list[str]:
    found = []
    for p in psutil.process_iter(["cmdline"]):
        cmd = " ".join(p.info["cmdline"] or [])
        if str(tmp_path) in cmd and "pytest" not in cmd:
            found.append(cmd[:200])
    return found


def test_forage_up_starts_each_host_s_agent_in_its_namespace_and_gives_the_inprocess_record(hosts, tmp_path):
    f = deployment_file(tmp_path, SCENARIO)
    argv = [sys.executable, "-m", "forage", "up", "--deploy", str(f), "--run-dir", str(tmp_path / "up"), "--json"]
    out = subprocess.run(argv, capture_output=True, text=True, timeout=600, cwd=Path(__file__).parent.parent)
    assert out.returncode == 0, out.stderr[-2000:]
    record = json.loads(out.stdout)
    assert record["collected"] == SCENARIO.resources
    # the terminal follows the run: the agents started, then the world's progress
    assert "forage up: 3 hosts' agents started (arena, swarm-a, swarm-b)" in out.stderr
    assert re.search(r"forage up: t = [\d,]+ s \(simulated\), \d+ delivered", out.stderr), out.stderr
    assert record["robot_hosts"] == {str(r): "swarm-a" if r < 4 else "swarm-b" for r in range(8)}
    for name, ids in (("swarm-a", [0, 1, 2, 3]), ("swarm-b", [4, 5, 6, 7])):
        host = json.loads((tmp_path / "up" / name / "host.json").read_text())
        assert host["processes"]["robot_ids"] == ids
        assert host["processes"]["orphans"] == 0
    assert record["counters"]["conserved"] and record["audit"]["ok"]
    # the robots' own counts come from every host, and the record on disk is the one printed
    assert record["audit"]["verified_boots"] == 8 and record["audit"]["unverified_boots"] == []
    assert record["audit"]["own_acked_visits"] == record["robot_counters"]["acked_visits"] > 0
    for on_disk in (tmp_path / "up" / "record.json", tmp_path / "up" / "arena" / "record.json"):
        assert json.loads(on_disk.read_text()) == record
    assert record["security"] == {"authentication": True, "access_control": True}
    expected = behaviour(run_trial(SCENARIO))  # lockstep over three hosts: the in-process record
    assert {k: record[k] for k in expected} == expected
    assert record["counters"].get("stalls", 0) == 0
    time.sleep(0.5)
    assert left_behind(tmp_path) == []


def test_forage_up_says_what_is_missing_before_starting_anything(tmp_path):
    f = deployment_file(tmp_path, SCENARIO)
    for pem in (tmp_path / "certs").glob("swarm-b.*"):
        pem.unlink()
    argv = [sys.executable, "-m", "forage", "up", "--deploy", str(f), "--run-dir", str(tmp_path / "up")]
    out = subprocess.run(argv, capture_output=True, text=True, timeout=60, cwd=Path(__file__).parent.parent)
    assert out.returncode == 2 and "swarm-b: missing" in out.stderr and "forage certs" in out.stderr
    assert not (tmp_path / "up").exists()


def _client(endpoint: str, auth=None, tls=None):
    import zenoh

    from protocol.session import config

    return zenoh.open(config("client", connect=[endpoint], auth=auth, tls=tls))


def _in_netns(ns: str, code: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter inside namespace ``ns`` (a client on that host)."""
    argv = ["ip", "netns", "exec", ns, sys.executable, "-c", code]
    return subprocess.run(argv, capture_output=True, text=True, timeout=60, cwd=Path(__file__).parent.parent)


def test_routers_admit_only_the_deployment_s_certificates_and_a_host_speaks_only_for_its_robots(hosts, tmp_path):
    from deploy.certs import host_certificate, new_ca

    f = deployment_file(tmp_path, SCENARIO.replace(robots=8))
    # a stranger's CA and a certificate claiming to be swarm-b
    key, cert = new_ca()
    skey, scert = host_certificate(key, cert, "host-swarm-b", ["10.213.78.3"])
    from cryptography.hazmat.primitives import serialization

    (tmp_path / "evil-ca.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    (tmp_path / "evil.pem").write_bytes(scert.public_bytes(serialization.Encoding.PEM))
    (tmp_path / "evil.key").write_bytes(
        skey.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
    )
    agents = {name: start_host(f, name, ns, tmp_path / name) for name, ns in (("arena", NS[0]), ("swarm-a", NS[1]))}
    try:
        _wait_file(tmp_path / "swarm-a" / "users.txt")
        certs = tmp_path / "certs"
        probe = f"""
import json, zenoh
from protocol.session import config
ok = {{}}
def attempt(name, tls, ep="tls/{HUB}:7447", auth=None):
    try:
        zenoh.open(config("client", connect=[ep], tls=tls, auth=auth)).close(); ok[name] = True
    except zenoh.ZError:
        ok[name] = False
evil = {{"root_ca_certificate": "{tmp_path}/evil-ca.pem", "enable_mtls": True,
        "connect_private_key": "{tmp_path}/evil.key", "connect_certificate": "{tmp_path}/evil.pem"}}
attempt("stranger's CA", evil)
attempt("no certificate", {{"root_ca_certificate": "{certs}/ca.pem"}})
attempt("plain tcp", None, ep="tcp/{HUB}:7447")
print(json.dumps(ok))
"""
        import time as _t

        _t.sleep(2.0)
        got = _in_netns(NS[2], probe)
        assert got.returncode == 0, got.stderr[-2000:]
        assert json.loads(got.stdout.strip().splitlines()[-1]) == {
            "stranger's CA": False,
            "no certificate": False,
            "plain tcp": False,
        }
        # a robot of swarm-a, at its own router, declares tokens for itself and for robot 5;
        # a client with swarm-a's own certificate and login, straight at the world's router
        # (a subverted router), for robot 2 and robot 6: only the robots of swarm-a get through.
        # swarm-a's launcher and that client publish swarm-b's process table: none arrives
        from protocol.keys import Keys
        from protocol.security import read_credentials

        keys = Keys(load_deployment(f).run)
        users = dict(line.split(":", 1) for line in (tmp_path / "swarm-a" / "users.txt").read_text().split())
        sock = f"unixsock-stream/{tmp_path}/swarm-a/router.sock"
        login = read_credentials(certs / "swarm-a.login")
        spoof = f"""
import time, zenoh
from protocol.session import config
from protocol.security import Credentials
robot1 = zenoh.open(config("client", connect=["{sock}"], auth=Credentials("robot-1", "{users["robot-1"]}")))
tls = {{"root_ca_certificate": "{certs}/ca.pem", "enable_mtls": True, "verify_name_on_connect": True,
        "connect_private_key": "{certs}/swarm-a.key", "connect_certificate": "{certs}/swarm-a.pem"}}
host = zenoh.open(config("client", connect=["tls/{HUB}:7447"], tls=tls,
                         auth=Credentials("{login.user}", "{login.password}")))
la = zenoh.open(config("client", connect=["{sock}"], auth=Credentials("launcher", "{users["launcher"]}")))
toks = [robot1.liveliness().declare_token("{keys.alive_robot(1, 999)}"),
        robot1.liveliness().declare_token("{keys.alive_robot(5, 999)}"),
        host.liveliness().declare_token("{keys.alive_robot(2, 998)}"),
        host.liveliness().declare_token("{keys.alive_robot(6, 998)}")]
print("declared", flush=True)
for _ in range(150):
    for s in (la, host):
        s.put("{keys.procs("swarm-b")}", b"forged")
    time.sleep(0.2)
"""
        argv = ["ip", "netns", "exec", NS[1], sys.executable, "-c", spoof]
        spoofer = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True, cwd=Path(__file__).parent.parent)
        try:
            assert spoofer.stdout.readline().strip() == "declared"
            hub_users = dict(line.split(":", 1) for line in (tmp_path / "arena" / "users.txt").read_text().split())
            look = f"""
import os, time, zenoh
from protocol.session import config
from protocol.security import Credentials
s = zenoh.open(config("client", connect=["unixsock-stream/{tmp_path}/arena/router.sock"],
                      auth=Credentials("launcher", "{hub_users["launcher"]}")))
tables = set()
sub = s.declare_subscriber("{keys.procs_all}", lambda sample: tables.add(str(sample.key_expr)))
time.sleep(3.0)
print(sorted(tables))
print(sorted(str(r.ok.key_expr).split("/", 3)[3] for r in s.liveliness().get("{keys.alive_robots}", timeout=2.0)
             if r.ok is not None), flush=True)
os._exit(0)  # (zenoh-python's callback thread would hold a normal exit up)
"""
            seen = _in_netns(NS[0], look)
            assert seen.returncode == 0, seen.stderr[-2000:]
            tables, tokens = seen.stdout.strip().splitlines()[-2:]
            assert tables == str([keys.procs("arena"), keys.procs("swarm-a")])  # the agents' own, none forged
            assert "robot/1/999" in tokens and "robot/2/998" in tokens
            assert "robot/5/999" not in tokens and "robot/6/998" not in tokens
        finally:
            spoofer.kill()
            spoofer.wait()
    finally:
        for proc in agents.values():
            proc.terminate()
        for proc in agents.values():
            proc.communicate(timeout=60)
    time.sleep(0.5)
    assert left_behind(tmp_path) == []


def _wait_file(path: Path, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        assert time.monotonic() < deadline, f"{path} never appeared"
        time.sleep(0.1)


def _progress(tmp_path: Path) -> dict:
    try:
        return json.loads((tmp_path / "arena" / "progress.json").read_text())
    except (OSError, ValueError):
        return {}


def _wait_sim(tmp_path: Path, sim_s: float, timeout_s: float = 300.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        got = _progress(tmp_path)
        if got.get("time_s", 0.0) >= sim_s:
            return got
        time.sleep(0.2)
    raise TimeoutError(f"the world's clock did not reach {sim_s} s")


def _kill_host(run_dir: Path, agent: subprocess.Popen) -> int:
    """SIGKILL a host's agent and every process it started, all at once: a lost machine."""
    victims = [psutil.Process(agent.pid)]
    for p in psutil.process_iter(["cmdline"]):
        if str(run_dir) in " ".join(p.info["cmdline"] or []) and p.pid != agent.pid:
            victims.append(p)
    for p in victims:
        p.kill()
    agent.wait()
    return len(victims)


def _after(record: dict, robots: range, tick: int) -> list[int]:
    """The robots of ``robots`` that delivered a resource after ``tick``."""
    dt = record["sim_time_s"] / record["sim_steps"]
    return [r for t, r in zip(record["collection_times_s"], record["collected_by"]) if r in robots and t / dt > tick]


def test_paced_hosts_cut_off_killed_and_lost_come_back_and_deliver(hosts, tmp_path):
    """Three losses in one paced run (paced, so that a lost host's robots are seen dead by
    their leases while the clock runs on):

    * second host (robots 0-3), by the fault plan: its link down for 5 s (five leases) at
      100 s (partition_host), then up: the same processes come back; then at 500 s lost by
      its own agent (all it runs, its router too, SIGKILLed: faults.host_down), and started
      again 5 s later with new boot ids;
    * third host (robots 4-7): its agent and all its processes SIGKILLed at 150 s, with at
      least half the resources out, and a new agent started 5 s later.

    It runs to a time limit 700 s past the last loss, not to the last resource (whose tail
    is long): every resource is still accounted for, delivered, lying or carried. The
    lost host's restarted robots, their memory empty, first deliver some 300 s after it
    (seen at 801-880 s): a limit of 900 s left some runs without one."""
    speed, scenario = 40.0, SCENARIO.replace(resources=24, time_limit_s=1200.0)
    away_s, cut_at, down_at = 5.0, 100.0, 500.0
    plan = {
        "partition_host": "swarm-a",
        "partition_at_s": cut_at,
        "partition_s": away_s * speed,
        "host_down": "swarm-a",
        "host_down_at_s": down_at,
        "host_down_s": away_s * speed,
    }
    f = deployment_file(tmp_path, scenario, clock="paced", speed=speed, faults=plan)
    agents = agents_of(tmp_path, f)
    try:
        at_kill = _wait_sim(tmp_path, 150.0)
        assert at_kill["delivered"] <= scenario.resources // 2
        assert _kill_host(tmp_path / "swarm-b", agents["swarm-b"]) >= 6  # agent, router, robots
        time.sleep(away_s)
        agents["swarm-b"] = start_host(f, "swarm-b", NS[2], tmp_path / "swarm-b")
        records = finish(agents)
    finally:
        for proc in agents.values():
            if proc.poll() is None:
                proc.kill()
    record, a = records["arena"], records["swarm-a"]
    assert 0 < record["collected"] <= scenario.resources and record["sim_time_s"] <= scenario.time_limit_s
    counters = record["counters"]
    assert counters["conserved"] and counters.get("conservation_violations", 0) == 0
    # every acknowledged upload stored once, and only of bound (robot, boot)s
    assert record["audit"]["ok"] and record["audit"]["duplicate_uploads"] == 0
    acked = sum(records[h]["robot_counters"]["acked_visits"] for h in ("swarm-a", "swarm-b"))
    assert acked <= record["store"]["visits"]
    lives, tick = record["lives"], scenario.params.world.tick_s
    died_b = [t for t, what, r in lives if what == "died" and r >= 4]
    back_b = [t for t, what, r in lives if what == "revive" and r >= 4]
    assert len(died_b) >= 4 and len(back_b) >= 4  # the killed host's robots died, then came back
    assert _after(record, range(4, 8), min(back_b)), "no robot of the returned host delivered"
    # the cut: robots 0-3 seen dead, then alive again, and delivering, before their host's loss
    cut = [t for t, what, r in lives if what == "died" and r < 4 and cut_at / tick - 1 <= t < down_at / tick]
    healed = [t for t, what, r in lives if what == "revive" and r < 4 and cut_at / tick <= t < down_at / tick]
    assert cut and healed, f"the cut-off host's robots: died {cut}, back {healed}"
    assert _after(record, range(0, 4), min(healed)), "no robot of the healed host delivered after the heal"
    # the loss: each of robots 0-3 dead once more and back once more
    assert sorted(r for t, what, r in lives if what == "died" and r < 4 and t >= down_at / tick) == [0, 1, 2, 3]
    assert sorted(r for t, what, r in lives if what == "revive" and r < 4 and t >= down_at / tick) == [0, 1, 2, 3]
    # each robot of both hosts: a process before its host's loss and one after (the cut and
    # the heal keep the processes)
    boots = {rid: {b for r, b in record["bound_boots"] if r == rid} for rid in range(8)}
    assert all(len(boots[r]) == 2 for r in range(8)), boots
    assert a["processes"]["robot_ids"] == [0, 1, 2, 3] and a["processes"]["orphans"] == 0
    assert len(set(a["processes"]["robot_pids_seen"])) == 8
    log = a["faults"]["log"]
    assert [e for e in log if e.startswith("link")] == ["link fh1 down", "link fh1 up"]
    assert [e for e in log if e.startswith("host")] == ["host swarm-a lost", "host swarm-a back"]
    assert records["swarm-b"]["faults"]["log"] == []
    time.sleep(0.5)
    assert left_behind(tmp_path) == []
