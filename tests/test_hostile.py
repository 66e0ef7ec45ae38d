"""A stranger on the same machine, and a robot that speaks for another: real processes,
real Zenoh, the router's real authentication and access rules (and, with --insecure,
the nodes' own checks alone)."""

import io
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil
import pytest
import zenoh
from rich.console import Console

from dashboard.render import plain, render_dashboard, render_events
from dashboard.state import DashState
from deploy.launcher import Launcher
from deploy.run import run_deployment
from protocol import codec
from protocol.keys import Keys
from protocol.messages import Command, ServerRequest
from protocol.scenario import Scenario
from protocol.security import OBSERVER, Credentials, robot_identity
from protocol.session import config

SMALL = Scenario(robots=4, arena_m=6.0, resources=6, seed=3)
MIB = 1024 * 1024


def _open(endpoint: str, auth: Credentials | None):
    return zenoh.open(config("client", connect=[endpoint], auth=auth))


def _leftovers(run: str) -> list[int]:
    return [p.pid for p in psutil.process_iter(["cmdline"]) if run in " ".join(p.info["cmdline"] or [])]


def _garbage_cmd(rid: int, boot: int = 1) -> bytes:
    return codec.encode(
        "cmd",
        Command((9.0, 9.0), 10**6, 0.1, False, "x"),
        robot_id=rid,
        boot_id=boot,
        tick=0,
        request_tick=-1,
        trips=0,
        queue_fill=0,
        self_woken=False,
    )


def _later(sim_s, action):
    done = []

    def on_tick(launcher):
        t = launcher.sim_time()
        if not done and t is not None and t >= sim_s:
            done.append(True)
            action(launcher)

    return on_tick


# -- authentication and access rules ---------------------------------------------------------


@pytest.mark.distributed
def test_without_credentials_no_session_opens_and_a_robot_speaks_only_for_itself():
    """Paced, because the server asks the world for the truth of a request only on the
    paced clock, and a forged truth queryable must not be asked."""
    seen = {}

    def attack(launcher):
        keys, ep = Keys(launcher.run), launcher.endpoint
        wrong = Credentials(robot_identity(3), "not-the-password")
        for auth in (None, wrong, Credentials("stranger", "x")):
            with pytest.raises(zenoh.ZError):
                _open(ep, auth)
        bad_observer = []
        with (
            _open(ep, launcher.own_credentials(OBSERVER)) as obs,
            _open(ep, launcher.own_credentials(robot_identity(3))) as r3,
        ):
            watch = [
                obs.declare_subscriber(key, lambda s, k=kind: _decodes(k, s, bad_observer))
                for kind, key in (("telemetry", keys.telemetry), ("grid", keys.grid), ("procs", keys.procs_all))
            ]
            served = []
            fake_truth = r3.declare_queryable(keys.truth, lambda q: served.append(q.key_expr))
            time.sleep(0.5)
            for _ in range(5):  # robot 4's key, and keys only the world or server may use
                r3.put(keys.cmd(4), _garbage_cmd(4))
                r3.put(keys.wake(3), b"not a wake")
                r3.put(keys.telemetry, b"not telemetry")
                r3.put(keys.grid, b"not a grid")
                r3.put(keys.procs("local"), b"not procs")
            seen["tick_end"] = [
                r.ok is not None or r.err is not None for r in r3.get(keys.tick, payload=b"x", timeout=1.0)
            ]
            seen["upload4"] = list(r3.get(keys.upload(4), payload=b"x", timeout=1.0))
            tok4 = r3.liveliness().declare_token(keys.alive_robot(4, 12345))
            second = r3.liveliness().declare_token(keys.alive_robot(3, 54321))  # allowed key
            for _ in range(3):  # robot 3's own cmd key reaches the world: the rules let it
                r3.put(keys.cmd(3), b"\xc1")
            replies = []
            for req in (
                ServerRequest(4, 1, 1, ((0.0, 0.0),)),  # another robot, own key
                ServerRequest(3, 2**31 - 1, 1, ((0.0, 0.0),)),
            ):  # a wrong boot
                payload = codec.encode("request", req, tick=1)
                for r in r3.get(keys.upload(3), payload=payload, timeout=3.0):
                    replies.append(r.err.payload.to_bytes().decode() if r.err else "ok")
            for size in (codec.MAX_BYTES["request"] + 1, 60_000, 70_000):  # the last: above the filter's cap
                for r in r3.get(keys.upload(3), payload=b"\0" * size, timeout=1.5):
                    replies.append(r.err.payload.to_bytes().decode() if r.err else "ok")
            seen["replies"] = replies
            time.sleep(1.5)  # the server asks the world for truth meanwhile (paced)
            seen["served_truth"] = len(served)
            for ent in (*watch, fake_truth, tok4, second):
                ent.undeclare()
        seen["bad_observer"] = len(bad_observer)

    sc = SMALL.replace(time_limit_s=500.0)  # well after the attack, which starts at 10 s
    launcher = Launcher(sc, clock="paced", speed=40.0)
    record = run_deployment(launcher, on_tick=_later(10.0, attack), callback_errors="raise")
    assert _leftovers(launcher.run) == []
    c = record["counters"]
    assert (record["collected"] == sc.resources or record["sim_time_s"] == sc.time_limit_s) and c["conserved"]
    assert record["security"] == {"authentication": True, "access_control": True}
    assert c["rejected.cmd"] == 3 == c["rejected.cmd.malformed"]  # robot 4's never arrived
    assert c["rejected.alive.duplicate"] == 1  # robot 3's second token: refused, not adopted
    assert c.get("deaths", 0) == 0 and c["silent_robots"] == 0
    assert record["robot_counters"]["rejected"] == 0  # no wake but the world's
    assert seen["bad_observer"] == 0 and seen["served_truth"] == 0
    assert seen["tick_end"] == [] and seen["upload4"] == []
    assert len(seen["replies"]) == 4
    assert seen["replies"][0].startswith("impostor")
    assert seen["replies"][1].startswith("wrong-boot")
    assert seen["replies"][2] == "too-large: request message of 8193 bytes exceeds 8192"
    assert seen["replies"][3] == "too-large: request message of 60000 bytes exceeds 8192"
    server = record["server"]
    assert server["counters"]["rejected.too-large"] == 2
    assert server["counters"]["rejected.impostor"] == 1
    assert server["counters"]["rejected.wrong-boot"] == 1
    assert server["audit"] and record["audit"]["unbound_uploads"] == 0


def _decodes(kind, sample, bad):
    try:
        codec.decode(kind, sample.payload.to_bytes())
    except codec.ProtocolError:
        bad.append(kind)


@pytest.fixture
def open_dir():
    """A directory every user may enter (pytest's own are not), so that only the files'
    own modes can keep another user out."""
    path = Path(tempfile.mkdtemp(prefix="forage-hostile-"))
    path.chmod(0o755)
    yield path
    shutil.rmtree(path, ignore_errors=True)


@pytest.mark.distributed
def test_the_credentials_stay_off_command_lines_and_other_users_cannot_read_them(open_dir):
    run_dir = open_dir / "run"
    run_dir.mkdir()
    run_dir.chmod(0o755)
    on_cmdlines = []

    def look(launcher):
        secrets = [c.password for c in launcher.credentials.values()]
        for p in psutil.process_iter(["cmdline"]):
            line = " ".join(p.info["cmdline"] or [])
            if launcher.run in line:
                on_cmdlines.extend(s for s in secrets if s in line)

    launcher = Launcher(SMALL.replace(robots=2, resources=3), run_dir=str(run_dir))
    run_deployment(launcher, on_tick=_later(1.0, look), callback_errors="raise")
    assert on_cmdlines == []
    for name in ("users.txt", "observer.credentials"):
        path = run_dir / name
        assert path.stat().st_mode & 0o777 == 0o600 and path.stat().st_uid == os.getuid()
        assert ":" in path.read_text()
        if os.getuid() == 0:  # (the tests run as root in CI)
            denied = subprocess.run(["cat", str(path)], user="nobody", capture_output=True)
            assert denied.returncode != 0 and denied.stdout == b""
    info = json.loads((run_dir / "connect.json").read_text())
    assert info == {
        "run": launcher.run,
        "endpoint": launcher.endpoint,
        "credentials": str(run_dir / "observer.credentials"),
        "insecure": False,
    }
    # store, logs, records, results, the connection file: every one its user's alone
    files = [p for p in run_dir.rglob("*") if p.is_file()]
    assert {"server.sqlite", "world.log", "world.json", "connect.json", "scenario.json"} <= {p.name for p in files}
    assert [p.name for p in files if p.stat().st_mode & 0o077] == []
    if os.getuid() == 0:
        denied = subprocess.run(["cat", str(run_dir / "connect.json")], user="nobody", capture_output=True)
        assert denied.returncode != 0


# -- with --insecure: the nodes' and observers' own checks ------------------------------------

HOSTILE_OBSERVED = [  # each of these once ended `forage up` in its monitor, with no record
    (
        "telemetry",
        {
            "tick": 1,
            "time_s": 1.0,
            "delivered": 0,
            "total": 1,
            "robots": [],
            "resources": [],
            "events": "x",
            "counters": {},
            "done": False,
            "wall_s": 1.0,
        },
    ),
    (
        "telemetry",
        {
            "tick": 1,
            "time_s": 1.0,
            "delivered": 0,
            "total": 1,
            "robots": [],
            "resources": [],
            "events": [],
            "counters": [1],
            "done": False,
            "wall_s": 1.0,
        },
    ),
    ("grid", {"n": 3, "cell_m": 1.0, "visits": [1], "reservations": "x", "waypoints": 1, "counters": None}),
    ("procs", {"procs": []}),
    ("procs", {"procs": {"robots": {"0": "x"}, "events": [None]}}),
]


def _raw(kind, fields):
    import msgpack

    return msgpack.packb({"v": codec.PROTOCOL_VERSION, "k": kind, **fields})


FLOOD = 500


def _rss_and_peak(pid):
    with open(f"/proc/{pid}/status") as f:
        status = dict(line.split(":", 1) for line in f if ":" in line)
    return int(status["VmRSS"].split()[0]) * 1024, int(status["VmHWM"].split()[0]) * 1024


@pytest.mark.distributed
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_insecure_hostile_messages_neither_end_the_run_nor_the_dashboard(root, tmp_path):
    run_dir = tmp_path / "run"
    up = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "forage",
            "up",
            "--insecure",
            "--robots",
            "4",
            "--arena",
            "6",
            "--resources",
            "6",
            "--seed",
            "3",
            "--time-limit",  # well after the last attack; the run's end is not what is tested
            "600",
            "--clock",
            "paced",
            "--speed",
            "30",
            "--run-dir",
            str(run_dir),
            "--json",
        ],
        cwd=root,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    dash = None
    try:
        info = _wait_for(lambda: json.loads((run_dir / "connect.json").read_text()))
        _wait_for(lambda: json.loads((run_dir / "progress.json").read_text())["time_s"] >= 0)
        dash = subprocess.Popen(
            [sys.executable, "-m", "forage", "dash", "--run-dir", str(run_dir)],
            cwd=root,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        keys, nodes = Keys(info["run"]), _nodes(up.pid, 6)
        with _open(info["endpoint"], None) as s:
            time.sleep(1.0)  # the dashboard's subscriptions are up
            for kind, fields in HOSTILE_OBSERVED:
                s.put(keys.procs("local") if kind == "procs" else getattr(keys, kind), _raw(kind, fields))
            # every one counted, a few logged (sent early and never dropped by our side, so all
            # of them reach a world that is still running)
            for _ in range(FLOOD):
                s.put(keys.cmd(0), b"\xc1", congestion_control=zenoh.CongestionControl.BLOCK)
            # a second token for a live robot, then withdrawn: neither kills it
            token = s.liveliness().declare_token(keys.alive_robot(0, 4242))
            time.sleep(0.5)
            token.undeclare()
            before = {pid: _rss_and_peak(pid) for pid in nodes}
            big = b"\0" * (50 * MIB)
            for key in (keys.cmd(0), keys.wake(1), keys.telemetry, keys.grid):
                s.put(key, big)
            for key in (keys.upload(0), keys.truth, keys.tick):
                list(s.get(key, payload=big, timeout=1.0))
            time.sleep(1.0)
            after = {pid: _rss_and_peak(pid) for pid in nodes if psutil.pid_exists(pid)}
        out, err = up.communicate(timeout=300)
        dash_rc = dash.wait(timeout=30)  # it ends when the run does (before the finally)
    finally:
        for proc in (up, dash):
            if proc is not None and proc.poll() is None:
                proc.kill()
    assert up.returncode == 0, err[-2000:]
    assert "WARNING: --insecure" in err
    record = json.loads(out)
    assert record["security"] == {"authentication": False, "access_control": False}
    assert record["collected"] == 6 or record["sim_time_s"] == 600.0  # it ran on to its end
    assert record["counters"]["conserved"] and record["processes"]["monitor_failures"] == []
    assert record["counters"]["rejected.alive.duplicate"] == 1
    assert record["counters"].get("deaths", 0) == 0
    assert dash_rc == 0, dash.stderr.read()[-2000:]
    assert record["counters"]["rejected.cmd.malformed"] >= FLOOD
    logged = (run_dir / "world.log").read_text().count("rejected")
    assert logged <= 30, logged  # a few lines a second, however many came
    assert set(after) == set(before)  # every node lived through it
    for pid, (rss, peak) in before.items():
        assert after[pid][1] <= max(peak, rss + 16 * MIB), (pid, before[pid], after[pid])


def _nodes(launcher_pid: int, count: int) -> list[int]:
    """The world, the server and the robots: the children that have opened a session."""

    def found():
        kids = [
            p
            for p in psutil.Process(launcher_pid).children()
            if any(m in " ".join(p.cmdline()) for m in ("-m world", "-m central_server", "-m robot_agent"))
        ]
        assert len(kids) == count
        return [p.pid for p in kids]

    return _wait_for(found)


def _wait_for(fn, timeout_s: float = 60.0):
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return fn()
        except (OSError, ValueError, KeyError, AssertionError, psutil.Error):
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def test_markup_and_control_characters_from_the_wire_are_drawn_as_plain_text():
    state = DashState(run="r")
    hostile = "[blink red]PWNED[/]\x1b[2J\u202e"
    state.on_telemetry(
        {
            "tick": 16,
            "tick_s": 0.0625,
            "time_s": 1.0,
            "delivered": 0,
            "total": 1,
            "robots": [[0.0, 0.0, 0.0, hostile[:32], False, True, 0, 0, 0.0]],
            "resources": [],
            "events": [],
            "counters": {},
            "done": False,
            "wall_s": 1.0,
        }
    )
    state.on_procs({"procs": {"robots": {}, "events": ["robot 0 said \x1b[5mhi"]}})
    buf = io.StringIO()
    console = Console(file=buf, width=120, height=40, force_terminal=True, color_system="truecolor")
    console.print(render_dashboard(state, 120, 40))
    console.print(render_events(state, 5))
    out = buf.getvalue()
    assert "[blink red]PWNED[/]" in out  # literally, not as a style
    assert "\x1b[5m" not in out and "\x1b[2J" not in out and "\u202e" not in out
    assert "\\u001b[5mhi" in out  # escaped where there is room to show it
    assert plain(hostile) == "[blink red]PWNED[/]\\u001b[2J\\u202e"


def test_a_bad_observer_message_is_counted_and_changes_nothing():
    from dashboard.live import apply_message

    state = DashState(run="r")
    for kind, fields in HOSTILE_OBSERVED:
        assert not apply_message(state, kind, _raw(kind, fields))
    assert not apply_message(state, "no-such-kind", b"")
    assert state.telemetry is None and state.grid is None and state.procs == {}
    assert sum(state.rejected.values()) == len(HOSTILE_OBSERVED) + 1


def test_a_trace_with_hostile_frames_replays_to_the_end(tmp_path):
    import msgpack

    from dashboard.replay import replay

    trace = tmp_path / "t.trace"
    good = codec.encode("procs", {"procs": {"robots": {}, "events": ["fine"]}})
    with open(trace, "wb") as f:
        for kind, fields in HOSTILE_OBSERVED:
            f.write(msgpack.packb([0.0, kind, _raw(kind, fields)]))
        f.write(msgpack.packb([0.0, "bogus", b"\x00"]))
        f.write(msgpack.packb([0.0, "procs", good]))
    state = replay(str(trace), speed=100.0, console=Console(file=io.StringIO(), width=100))
    assert state.rejected and any("fine" in what for _, what in state.events)


def test_the_router_rules_cover_every_key_and_message_the_nodes_use():
    """The rules table (protocol/security.py) against what the nodes declare: every key a
    node uses is granted to its role, and the docs' table lists each role's rights."""
    from protocol.security import RIGHTS, rights_markdown

    keys = Keys("r")
    used = {  # role -> (message, key under swarm/r/) the nodes' code uses
        "robot": [
            ("put", "robot/{r}/cmd"),
            ("declare_subscriber", "robot/{r}/wake"),
            ("query", "server/upload/{r}"),
            ("liveliness_token", "alive/robot/{r}/*"),
            ("declare_liveliness_subscriber", "alive/world"),
        ],
        "server": [
            ("declare_queryable", "server/upload/*"),
            ("declare_queryable", "server/tick"),
            ("put", "server/grid"),
            ("query", "world/truth"),
            ("liveliness_token", "alive/server"),
            ("declare_liveliness_subscriber", "alive/world"),
        ],
        "launcher": [
            ("put", "launcher/procs/{h}"),
            ("declare_subscriber", "world/telemetry"),
            ("declare_subscriber", "server/grid"),
            ("declare_subscriber", "launcher/procs/*"),
            ("declare_liveliness_subscriber", "alive/robot/*/*"),
        ],
        "observer": [("declare_subscriber", k) for k in ("world/telemetry", "server/grid", "launcher/procs/*")],
    }
    for role, uses in used.items():
        granted = [(m, k) for flow, ms, ks in RIGHTS[role] if flow == "ingress" for m in ms for k in ks]
        for m, key in uses:  # a use is granted by a rule whose key expression includes its key
            assert any(m == gm and zenoh.KeyExpr(gk).includes(zenoh.KeyExpr(key)) for gm, gk in granted), (role, m, key)
    # every key the Keys class builds is in some rule
    built = {
        keys.wake(0),
        keys.cmd(0),
        keys.upload(0),
        keys.tick,
        keys.grid,
        keys.truth,
        keys.telemetry,
        keys.procs("local"),
        keys.alive_robot(0, 1),
        keys.alive_world,
        keys.alive_server,
    }
    patterns = {k.format(r=0, h="local") for rights in RIGHTS.values() for _, _, ks in rights for k in ks}
    for key in built:
        rel = key.removeprefix(keys.prefix + "/")
        assert any(_matches(p, rel) for p in patterns), rel
    doc = (Path(__file__).parent.parent / "docs" / "protocol.md").read_text()
    assert rights_markdown() in doc  # the docs' table is the rules' own


def _matches(pattern: str, key: str) -> bool:
    p, k = pattern.split("/"), key.split("/")
    return len(p) == len(k) and all(a in ("*", b) for a, b in zip(p, k))


@pytest.mark.distributed
def test_a_run_that_starts_with_tokens_that_are_not_its_robots_says_so():
    """Tokens declared before the start by something that is not a robot once made a
    lockstep run start without its robots and still call itself conserved. The world
    binds the first token of each robot id; the robots' own tokens that come after are
    refused (counted), and the record says its bound processes never answered."""
    from protocol.session import free_port
    from world.node import WorldNode

    keys, endpoint = Keys("run-fake"), f"tcp/127.0.0.1:{free_port()}"
    sc = Scenario(robots=2, arena_m=6.0, resources=4, time_limit_s=30.0)
    with (
        zenoh.open(config("router", listen=[endpoint])) as router,
        zenoh.open(config("client", connect=[endpoint])) as stranger,
        zenoh.open(config("client", connect=[endpoint])) as robots,
    ):
        node = WorldNode(router, keys, sc, "lockstep", deadline_s=0.3, startup_s=20.0)
        try:
            live = stranger.liveliness()
            tokens = [live.declare_token(keys.alive_server)]
            tokens += [live.declare_token(keys.alive_robot(r, 1000 + r)) for r in range(2)]
            _wait_for(lambda: _assert(node.inbox.qsize() == 3))
            tokens += [robots.liveliness().declare_token(keys.alive_robot(r, 7 + r)) for r in range(2)]
            _wait_for(lambda: _assert(node.inbox.qsize() == 5))
            record = node.run()
            assert node.machine.boots == {0: 1000, 1: 1001}  # the first of each, never replaced
            for token in tokens:
                token.undeclare()
        finally:
            node.close()
    c = record["counters"]
    assert c["rejected.alive.duplicate"] == 2 and c.get("deaths", 0) == 0
    assert c["silent_robots"] == 2 and c["conserved"] is False
    assert record["collected"] == 0 and record["censored"]


def _assert(condition: bool) -> None:
    assert condition


def test_rejections_are_all_counted_and_a_few_logged_each_second():
    import logging

    class Clock:
        now = 0.0

        def __call__(self):
            return self.now

    lines = []
    log = logging.getLogger("test-rejections")
    log.addHandler(handler := logging.Handler())
    handler.emit = lambda rec: lines.append(rec.getMessage())
    clock = Clock()
    from protocol.rejections import Rejections

    r = Rejections(log, per_s=3, clock=clock)
    for i in range(1000):
        r.note("malformed", f"cmd {i}")
    clock.now = 1.5
    r.note("oversized", "big")
    assert r.counts == {"malformed": 1000, "oversized": 1}
    assert len(lines) == 4 and "997 more not logged" in lines[-1]
    log.removeHandler(handler)


# -- a robot's own credentials against the grid ----------------------------------------------

POISON = (2.7123, -2.7321)  # a point no genuine upload or find names: every forgery carries it
POISON_CELL = (5, 0)  # its cell in a 6 m arena of 1 m cells
REFUSED = ("not-this-visit", "outside-nest", "duplicate-trip", "implausible")


def _served(db: Path, rid: int):
    """The server's stored last served request of robot ``rid``: (boot, visit, trip, tick)."""
    import sqlite3

    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=0.5)
        try:
            return con.execute("SELECT boot_id, visit, trip, tick FROM served WHERE robot_id = ?", (rid,)).fetchone()
        finally:
            con.close()
    except sqlite3.Error:
        return None


def _poisoner(endpoint, auth, keys: Keys, db: Path, replies: list, stop):
    """Robot 3's credentials (or none, --insecure): each time robot 3 has just been served in
    the nest, repeat uploads on its key at once: its own trip, newer and older trips, each
    with a batch of far positions and a pheromone at the same far point."""
    with _open(endpoint, auth) as s:
        last = None
        while not stop.is_set():
            row = _served(db, 3)
            if row is None or row == last:
                time.sleep(0.005)
                continue
            last = row
            boot, _, trip, tick = row
            for t in (trip, trip + 1, trip + 7, max(trip - 1, 0), trip, trip + 2):
                req = ServerRequest(3, boot, t, (POISON,) * 20, POISON, True, True)
                for r in s.get(keys.upload(3), payload=codec.encode("request", req, tick=tick), timeout=3.0):
                    if r.ok is not None:
                        got = codec.decode("reply", r.ok.payload.to_bytes())
                        replies.append(got["error"] or f"acked {got}")
                    else:
                        replies.append(r.err.payload.to_bytes().decode())


def _poison_run(insecure: bool):
    import threading

    launcher = Launcher(POISONED, clock="paced", speed=20.0, insecure=insecure)
    replies, stop, started = [], threading.Event(), []

    def start(launcher):
        if not started and launcher.sim_time() is not None:
            auth = None if insecure else launcher.own_credentials(robot_identity(3))
            db, keys = launcher.dir / "server.sqlite", Keys(launcher.run)
            t = threading.Thread(target=_poisoner, args=(launcher.endpoint, auth, keys, db, replies, stop))
            t.start()
            started.append(t)

    try:
        record = run_deployment(launcher, on_tick=start, callback_errors="raise")
    finally:
        stop.set()
        for t in started:
            t.join(timeout=10)
    return launcher, record, replies


# paced at x20: the race between a robot's genuine request and the forgeries is what this
# tests; 300 simulated seconds hold a few dozen nest visits
POISONED = Scenario(algorithm="gcfa", robots=4, arena_m=6.0, resources=6, seed=3, time_limit_s=300.0)


def _assert_not_poisoned(launcher, record, replies):
    from deploy.store_audit import ledger_cells

    # to its time limit, or (paced: the race can go faster) to its last resource
    ended = record["sim_time_s"] == POISONED.time_limit_s or record["collected"] == POISONED.resources
    assert ended and record["counters"]["conserved"], (record["sim_time_s"], record["collected"])
    assert replies and all(r.split(":")[0] in REFUSED for r in replies), replies
    assert "not-this-visit" in {r.split(":")[0] for r in replies}  # some came while it stood in the nest
    server = record["server"]["counters"]
    assert sum(server.get(f"rejected.{reason}", 0) for reason in REFUSED) >= len(replies)
    a = record["audit"]
    assert a["ok"] and a["excess_visits"] == {} and a["lost_visits"] == {} and a["unverified_boots"] == []
    assert a["stored_visits"] >= a["own_acked_visits"] and a["stored_visits"] == record["store"]["visits"]
    db = launcher.dir / "server.sqlite"
    import sqlite3

    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    stored = dict(((ix, iy), c) for ix, iy, c in con.execute("SELECT ix, iy, count FROM visits"))
    laid = con.execute("SELECT COUNT(*) FROM waypoints WHERE x = ? AND y = ?", POISON).fetchone()[0]
    con.close()
    # the forged cell holds what the genuine robots' acknowledged uploads put there, no more
    assert stored.get(POISON_CELL, 0) == ledger_cells(db).get(POISON_CELL, 0) < 20
    assert laid == 0


@pytest.mark.distributed
def test_a_robots_own_credentials_cannot_poison_the_grid():
    _assert_not_poisoned(*_poison_run(insecure=False))


@pytest.mark.distributed
def test_without_access_rules_a_stranger_cannot_poison_the_grid_either():
    launcher, record, replies = _poison_run(insecure=True)
    assert record["security"] == {"authentication": False, "access_control": False}
    _assert_not_poisoned(launcher, record, replies)


@pytest.mark.distributed
def test_an_observer_s_wildcard_subscription_gets_exactly_what_it_may_read():
    """swarm/<run>/** as the observer: telemetry and grid arrive, no wake, no command, and no
    robot liveliness (its keys carry boot ids)."""
    import collections
    import threading

    launcher = Launcher(Scenario(robots=3, arena_m=6.0, resources=4, seed=2, time_limit_s=200.0), "paced", speed=20.0)
    seen, stop, started = collections.Counter(), threading.Event(), []

    def watch():
        auth = launcher.own_credentials(OBSERVER)
        prefix = f"swarm/{launcher.run}/"
        with _open(launcher.endpoint, auth) as s:
            sub = s.declare_subscriber(prefix + "**", lambda smp: seen.update([str(smp.key_expr)[len(prefix) :]]))
            live = s.liveliness().declare_subscriber(prefix + "**", lambda smp: seen.update(["liveliness"]))
            stop.wait(15)
            sub.undeclare()
            live.undeclare()

    def start(launcher):
        if not started and launcher.sim_time() is not None:
            started.append(threading.Thread(target=watch))
            started[0].start()

    try:
        run_deployment(launcher, on_tick=start, callback_errors="raise")
    finally:
        stop.set()
        for t in started:
            t.join(timeout=10)
    assert seen["world/telemetry"] > 5 and seen["server/grid"] > 0
    assert set(seen) <= {"world/telemetry", "server/grid", "launcher/procs/local"}, seen


@pytest.mark.distributed
def test_forage_echo_prints_what_an_observer_may_read_decoded(root, tmp_path):
    run_dir = tmp_path / "run"
    up = subprocess.Popen(
        [sys.executable, "-m", "forage", "up", "--robots", "3", "--arena", "6", "--resources", "4", "--clock", "paced"]
        + ["--speed", "10", "--time-limit", "200", "--run-dir", str(run_dir), "--json"],
        cwd=root,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _wait_for(lambda: json.loads((run_dir / "connect.json").read_text()))
        _wait_for(lambda: json.loads((run_dir / "progress.json").read_text())["time_s"] >= 0)
        echo = [sys.executable, "-m", "forage", "echo", "--run-dir", str(run_dir)]
        lines = subprocess.run([*echo, "--json", "--count", "6"], cwd=root, capture_output=True, text=True, timeout=60)
        assert lines.returncode == 0, lines.stderr
        got = [json.loads(line) for line in lines.stdout.splitlines()]
        assert len(got) == 6 and {g["key"].rsplit("/", 2)[-2] for g in got} <= {"world", "server", "procs"}
        telemetry = [g["message"] for g in got if g["key"].endswith("world/telemetry")]
        assert telemetry and {"time_s", "delivered", "robots"} <= set(telemetry[0])
        robot = telemetry[0]["robots"][0]  # named fields, not a bare row
        assert set(robot) == {"x", "y", "heading", "state", "carrying", "alive", "trips", "queue", "heard"}
        table = subprocess.run(
            [*echo, "--key", "grid", "--count", "1"], cwd=root, capture_output=True, text=True, timeout=60
        )
        assert table.returncode == 0 and "6x6 grid" in table.stdout
        wake = subprocess.run([*echo, "--key", "robot/0/wake"], cwd=root, capture_output=True, text=True, timeout=60)
        assert wake.returncode == 2 and wake.stderr.count("\n") == 1
        assert "an observer may read telemetry, grid, procs only" in wake.stderr
    finally:
        up.kill() if up.poll() is None else None
        up.communicate(timeout=60)
