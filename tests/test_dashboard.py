"""The dashboard, rendered for real from a recorded run (tests/data/dashboard, made by
scripts/dashboard_trace.py from a real deployment), and end to end in tmux."""

import json
import re
import shutil
import subprocess
import time
from pathlib import Path

import pytest
from rich.console import Console

from dashboard.live import apply_message
from dashboard.render import (
    GLYPHS,
    render_dashboard,
    render_events,
    render_map,
    render_network,
    render_progress,
    render_robots,
    render_server,
    render_summary,
)
from dashboard.replay import frames
from dashboard.state import DashState

SIZES = [(80, 24), (160, 50)]
RECORDED = Path(__file__).parent / "data" / "dashboard"


@pytest.fixture(scope="module")
def recorded():
    """A real run's telemetry, grid and process table as forage up's monitor recorded them,
    and the run's record (6 robots, 7 m, 10 resources, lockstep)."""
    return str(RECORDED / "run.trace"), json.loads((RECORDED / "record.json").read_text())


def replayed(trace, fraction=1.0):
    state = DashState()
    items = list(frames(trace))
    for _, kind, payload in items[: max(1, int(len(items) * fraction))]:
        apply_message(state, kind, payload)
    return state


def text_of(renderable, width, height=None) -> str:
    console = Console(record=True, width=width, height=height, color_system=None)
    console.print(renderable)
    return console.export_text()


def test_the_trace_holds_telemetry_grid_and_processes(recorded):
    trace, record = recorded
    kinds = {kind for _, kind, _ in frames(trace)}
    assert kinds == {"telemetry", "grid", "procs"}
    state = replayed(trace)
    assert state.done and state.telemetry["delivered"] == record["collected"] == 10


@pytest.mark.parametrize("width, height", SIZES)
def test_progress_panel_shows_the_collection(recorded, width, height):
    state = replayed(recorded[0])
    text = text_of(render_progress(state), width)
    assert "delivered 10/10 (100%)" in text and "DONE" in text
    assert "100%:" in text  # the time each tenth was reached


@pytest.mark.parametrize("width, height", SIZES)
def test_robot_table_lists_every_robot_with_state(recorded, width, height):
    state = replayed(recorded[0], 0.5)
    text = text_of(render_robots(state, 10, width // 2), width // 2)
    for rid in range(6):
        assert f"\n│ {rid:>3} " in text or f"  {rid} " in text
    states = {r["state"] for r in state.robots()}
    assert any(s[:9] in text for s in states if s)
    assert "robots (6)" in text


def test_robot_table_truncates_sensibly_for_many_robots():
    state = DashState()
    state.telemetry = {
        "robots": [[0, 0, 0, "searching", False, i != 40, 1, 3, 0.1 * i] for i in range(64)],
        "time_s": 1.0,
        "wall_s": 1.0,
        "delivered": 0,
        "total": 48,
    }
    text = text_of(render_robots(state, 8, 60), 60)
    assert "robots (64), 56 more not shown" in text
    assert "dead" in text  # the dead one comes first


@pytest.mark.parametrize("width, height", SIZES)
def test_map_draws_nest_robots_and_resources(recorded, width, height):
    state = replayed(recorded[0], 0.3)
    text = text_of(render_map(state, width // 2, height - 5), width // 2)
    assert "arena 7 m" in text
    assert "·" in text  # resources still out there
    inside = "".join(line[1:-1] for line in text.splitlines()[1:-1])  # within the frame
    glyphs = ({g for g, _ in GLYPHS.values()} | {g.upper() for g, _ in GLYPHS.values()}) - {"N"}
    assert sum(ch in glyphs for ch in inside) >= 1  # robots (several may share a cell)
    # the nest is drawn where no robot stands on it (one may, at any frame of the run)
    state.telemetry = {**state.telemetry, "robots": []}
    assert "N" in text_of(render_map(state, width // 2, height - 5), width // 2)
    state.show_grid = False
    assert "grid off" in text_of(render_map(state, width // 2, height - 5), width // 2)


@pytest.mark.parametrize("width", [40, 80, 160])
def test_the_map_s_legend_is_whole_at_every_width(recorded, width):
    state = replayed(recorded[0], 0.5)
    lines = text_of(render_map(state, width, 30), width).splitlines()
    text = " ".join(" ".join(line.strip("│╭╮╰╯─ ") for line in lines).split())  # the wrapping undone
    for mark in ("N=nest", "·=resource", "s=searching", "x=dead", "UPPER=carrying", "shade: grid visits"):
        assert mark in text, (mark, width)


def test_the_header_says_paused_replay_and_the_keys(recorded):
    state = replayed(recorded[0], 0.5)
    live = text_of(render_progress(state), 100)
    assert "x real time" in live and "q quit · p pause · g grid" in live and "PAUSED" not in live
    assert "heard ago: wall seconds" in text_of(render_robots(state, 10, 100), 100)  # its unit
    state.paused = True
    assert "PAUSED: the run goes on (p resumes)" in text_of(render_progress(state), 120)
    state.replay_speed, state.run = 8.0, "run.trace"
    replay = text_of(render_progress(state), 100)
    assert "replay at 8x simulated time" in replay and "replay: run.trace" in replay and "+ / - speed" in replay


def test_live_tenths_are_the_record_s_own(recorded):
    """The world tells each tenth at its delivery's tick: the dashboard shows the record's
    times, not the times the telemetry that saw them went out."""
    trace, record = recorded
    state = replayed(trace)
    assert [state.tenths[k] for k in range(1, 11)] == record["fraction_times_s"]
    assert "10 % collected (robot" in text_of(render_events(replayed(trace, 0.2), 20), 60)


def test_a_plugin_s_own_states_are_drawn_by_their_first_letter_and_named_in_the_legend(recorded):
    state = replayed(recorded[0], 0.3)
    rows = state.telemetry["robots"]
    names = ["walking", "travelling", "\x1b[31mevil", "walking", "", "zoning"]
    state.telemetry = {**state.telemetry, "robots": [[*r[:3], n, False, True, *r[6:]] for r, n in zip(rows, names)]}
    text = text_of(render_map(state, 100, 30), 100)
    assert "w=walking" in text and "t=travelling" in text and "z=zoning" in text
    assert "\x1b" not in text and "\\u001b[31mevil" in text  # a hostile name, escaped
    inside = "".join(line[1:-1] for line in text.splitlines()[1:-1])
    assert {"w", "t", "z"} <= set(inside)


def test_server_network_and_events_panels(recorded):
    state = replayed(recorded[0])
    server = text_of(render_server(state), 60)
    assert "uploads accepted" in server and "grid 7x7" in server
    network = text_of(render_network(state), 60)
    assert "p99" in network and "stalls 0" in network
    events = text_of(render_events(state, 20), 60)
    assert "delivered 10/10" in events


@pytest.mark.parametrize("width, height", SIZES)
def test_whole_screen_fits_the_terminal(recorded, width, height):
    state = replayed(recorded[0], 0.6)
    text = text_of(render_dashboard(state, width, height), width, height)
    lines = text.rstrip("\n").split("\n")
    assert len(lines) <= height and max(len(line) for line in lines) <= width
    assert "collection" in text and "robots" in text and "arena" in text


def test_summary_is_the_record_in_human_form(recorded):
    text = text_of(render_summary(recorded[1]), 100)
    assert "collected" in text and "10 / 10" in text and "run summary" in text
    assert "behind" not in text and "busy" not in text  # lockstep keeps no schedule
    rec = recorded[1]
    paced = {
        **rec,
        "counters": {
            **rec["counters"],
            "tick_lag_max_ms": 61.3,
            "tick_lag_p99_ms": 14.5,
            "machine_cores": 2,
            "machine_busy_pct": 31.4,
            "machine_busy_peak_pct": 93.6,
        },
    }
    text = text_of(render_summary(paced), 100)
    assert "ticks up to 61.3 ms behind schedule (p99 14.5 ms)" in text
    assert "2 cores: 94 % busy at the busiest 0.25 s, 31 % over the run" in text
    assert "access rules on" in text_of(render_summary(rec), 100)  # the default
    a = rec["audit"]
    assert f"ok: {a['stored_visits']:,} visits stored, {a['own_acked_visits']:,} acknowledged" in text_of(
        render_summary(rec), 120
    )
    exposed = {
        **rec,
        "security": {"authentication": False, "access_control": False},
        "audit": {**a, "ok": False, "unbound_uploads": 3, "excess_visits": {"3": 40}, "stored_visits": 90},
        "processes": {**rec["processes"], "monitor_failures": ["KeyError: [x]"]},
    }
    text = text_of(render_summary(exposed), 120)
    assert "OFF (--insecure)" in text and "3 uploads of unbound boots" in text
    assert "excess visits by robot {'3': 40}" in text and "90 visits stored" in text
    assert "failed, the run went on: KeyError: [x]" in text


@pytest.mark.distributed  # real processes, real Zenoh sessions
@pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")
def test_a_paced_forage_up_in_tmux_shows_map_obstacles_progress_and_robots_and_ends_clean(root, tmp_path):
    """The main job's screen, on the paced clock (the dashboard reads the world's telemetry
    alike on both clocks), with a time limit so that it ends in seconds."""
    session = f"forage-test-{time.monotonic_ns()}"
    trace = tmp_path / "run.trace"
    world = tmp_path / "pillar.toml"  # an obstacle the map draws
    world.write_text("[[obstacles]]\nbox = [1.5, 1.5, 3.5, 2.0]\n")
    cmd = f"cd {root} && {root}/.venv/bin/python -m forage up --scenario {world} --robots 6 --arena 8 --resources 14"
    cmd += f" --seed 2 --clock paced --speed 40 --time-limit 400 --trace {trace}; sleep 30"
    subprocess.run(["tmux", "new-session", "-d", "-s", session, "-x", "100", "-y", "30", cmd], check=True)

    def pane() -> str:
        return subprocess.run(["tmux", "capture-pane", "-p", "-t", session], capture_output=True, text=True).stdout

    try:
        shots = []
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            shot = pane()
            if "collection" in shot and "robots (6)" in shot:
                shots.append(shot)
                if len(shots) >= 2 and shots[-1] != shots[0]:
                    break
            if "run summary" in shot:
                break
            time.sleep(0.7)
        assert shots, pane()
        first = shots[0]
        assert "arena 8 m" in first and "delivered" in first and "robots (6)" in first
        assert first.count("█") >= 6 and "█=obstacle" in first
        assert len(shots) >= 2 and shots[-1] != shots[0]  # it updates
        while time.monotonic() < deadline and "run summary" not in pane():
            time.sleep(0.5)
        end = pane()
        assert "run summary" in end and "censored at 400 s" in end and "40 x real time" in end  # paced
        assert "╭" not in end  # the live screen is gone: the terminal is clean
        collected = re.search(r"collected\s*│\s*(\d+) / 14", end)
        assert collected, end
        # the trace it recorded replays to the end it showed
        assert {kind for _, kind, _ in frames(str(trace))} == {"scenario", "telemetry", "grid", "procs"}
        assert replayed(str(trace)).telemetry["delivered"] == int(collected.group(1))
    finally:
        subprocess.run(["tmux", "kill-session", "-t", session], capture_output=True)


def _end_estimates():
    """On each committed Experiment II run, at 25, 50 and 75 % of its end: the dashboard's
    estimate of the end and the linear one, as a share of the true end."""
    import numpy as np
    import pandas as pd

    from dashboard.render import expected_end_s

    runs = pd.read_parquet(Path(__file__).parent.parent / "experiments" / "paper" / "results" / "exp2_tenths.parquet")
    out = {q: ([], []) for q in (0.25, 0.5, 0.75)}
    for times in runs.loc[~runs["censored"], "collection_times_s"]:
        times = np.asarray(times)
        end, n = times[-1], len(times)
        for q, (ours, linear) in out.items():
            done = int((times <= q * end).sum())
            if 0 < done < n:
                ours.append(expected_end_s(q * end, done, n) / end)
                linear.append(q * end * n / done / end)
    return out


def test_the_run_shape_is_the_committed_runs_median():
    import numpy as np
    import pandas as pd

    from dashboard.render import RUN_SHAPE

    runs = pd.read_parquet(Path(__file__).parent.parent / "experiments" / "paper" / "results" / "exp2_tenths.parquet")
    done = runs[~runs["censored"]]
    shares = np.array([np.asarray(f, dtype=float) / f[-1] for f in done["fraction_times_s"]])
    assert tuple(np.round(np.median(shares, axis=0), 2)) == RUN_SHAPE


def test_the_estimated_end_beats_the_linear_one_on_the_committed_runs():
    import numpy as np

    for q, (ours, linear) in _end_estimates().items():
        err, lin = np.abs(np.array(ours) - 1), np.abs(np.array(linear) - 1)
        assert np.median(err) < np.median(lin), q
        assert np.median(err) < 0.25, (q, np.median(err))  # the typical run: within a quarter


@pytest.mark.distributed
def test_forage_dash_names_a_wrong_run_and_ends_with_the_record_s_summary(root, tmp_path):
    import sys

    run_dir = tmp_path / "run"
    up = subprocess.Popen(
        [sys.executable, "-m", "forage", "up", "--robots", "3", "--arena", "6", "--resources", "4"]
        + ["--clock", "paced", "--speed", "20", "--time-limit", "300", "--run-dir", str(run_dir), "--json"],
        cwd=root,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while not (run_dir / "connect.json").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        info = json.loads((run_dir / "connect.json").read_text())
        dash = [sys.executable, "-m", "forage", "dash"]
        right = subprocess.Popen([*dash, "--run-dir", str(run_dir)], cwd=root, stdout=subprocess.PIPE, text=True)
        wrong = subprocess.run(
            [*dash, "--run", "no-such-run", "--connect", info["endpoint"], "--credentials", info["credentials"]],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert wrong.returncode == 1
        assert "no telemetry from run 'no-such-run' in 10 s: is the name right?" in wrong.stderr
        out, _ = right.communicate(timeout=120)
        assert right.returncode == 0 and "run summary" in out  # not a blank screen at the end
    finally:
        up.kill() if up.poll() is None else None
        up.communicate(timeout=60)


def test_on_the_committed_default_run_the_time_to_go_is_within_a_quarter_of_the_end():
    """tests/data/dashboard/default.trace: forage up on the built-in default (16 robots,
    48 resources, lockstep), the run docs/dashboard.md's frame is drawn from."""
    from dashboard.render import expected_end_s

    record = json.loads((RECORDED / "default_record.json").read_text())
    end = record["completion_time_s"]
    state, items = DashState(), iter(frames(str(RECORDED / "default.trace")))
    for q in (0.25, 0.5, 0.75):
        while state.telemetry is None or state.telemetry["time_s"] < q * end:
            _, kind, payload = next(items)
            apply_message(state, kind, payload)
        t = state.telemetry
        estimate = expected_end_s(t["time_s"], t["delivered"], t["total"])
        assert abs(estimate / end - 1) <= 0.25, (q, estimate, end)


def test_the_summary_of_a_run_over_hosts_counts_every_host_s_robots_and_an_interrupted_one_says_so(recorded):
    rec = recorded[1]
    over_hosts = {**rec, "processes": {**rec["processes"], "robots": 0}, "robot_hosts": {"0": "a", "1": "b", "2": "b"}}
    assert "3 robots on 2 hosts" in text_of(render_summary(over_hosts), 120)
    stopped = {**rec, "completion_time_s": None, "interrupted": True, "sim_time_s": 168.0}
    assert "interrupted at 168 s (simulated)" in text_of(render_summary(stopped), 120)


def test_echo_names_a_telemetry_robot_s_fields(recorded):
    from dashboard.echo import named
    from dashboard.replay import frames
    from protocol import codec

    _, kind, payload = next(f for f in frames(recorded[0]) if f[1] == "telemetry")
    msg = codec.decode(kind, payload)
    robot = named(kind, msg)["robots"][0]
    assert robot["x"] == msg["robots"][0][0] and robot["state"] == msg["robots"][0][3]
    assert named("grid", {"n": 1}) == {"n": 1}


def test_the_header_floors_its_share_and_knows_a_run_bound_for_its_time_limit(recorded):
    from protocol.scenario import Scenario

    state = replayed(recorded[0], 0.5)
    state.telemetry = {**state.telemetry, "delivered": 43, "total": 48, "time_s": 150.0}
    assert "delivered 43/48 (89%)" in text_of(render_progress(state), 160)
    assert "sim s to go" in text_of(render_progress(state), 160)
    state.scenario = Scenario(time_limit_s=160.0)  # at this pace the end lies beyond it
    said = text_of(render_progress(state), 200)
    assert "on course to stop at the time limit, 160 s" in said and "to go" not in said


class _Keys:
    """Key presses as a script: one each time the player looks."""

    tty = False

    def __init__(self, *script):
        self.script = list(script)

    def pressed(self):
        return [self.script.pop(0)] if self.script else []


def _player(trace):
    import io

    from rich.console import Console
    from rich.live import Live

    from dashboard.live import LiveView
    from dashboard.replay import _Player

    state = DashState(run=trace, replay_speed=1.0)  # a second a second: only seeking gets anywhere
    view = LiveView(state, Console(file=io.StringIO(), width=100))
    return _Player(trace, state, view, []), Live(console=view.console, auto_refresh=False)


def test_a_replay_plays_simulated_time_and_seeks_on_and_back(recorded):
    trace, record = recorded
    player, live = _player(trace)
    with live:
        assert player.play(_Keys(*"]" * 15), live)  # 15 minutes of simulated time on: the end
    assert player.state.telemetry["delivered"] == record["collected"]
    player, live = _player(trace)
    with live:
        assert not player.play(_Keys("]", "]", "]", "["), live)  # back a minute: the trace again
        assert 119 <= player.clock <= 121 and player.state.telemetry is None  # rebuilt from its start
        player.state.replay_speed = 1e6
        assert player.play(_Keys(), live)
    assert player.state.telemetry["delivered"] == record["collected"]
