"""Pure renderers: DashState -> rich renderables. No I/O, no Zenoh, easy to test.

One function a panel, with the layout that sizes them all; long because the panels
share their formatting helpers and the layout's arithmetic."""

from __future__ import annotations

import functools
import re
import textwrap
from typing import Any

import numpy as np
from rich.console import Group
from rich.layout import Layout
from rich.panel import Panel
from rich.progress_bar import ProgressBar
from rich.table import Table
from rich.text import Text

from dashboard.state import DashState
from protocol.obstacles import Obstacles

GLYPHS = {  # state -> (glyph, colour); upper case while carrying
    "departing": ("d", "cyan"),
    "to_block": ("t", "cyan"),
    "searching": ("s", "yellow"),
    "spiral": ("o", "magenta"),
    "sweep": ("w", "magenta"),
    "surveying": ("v", "green"),
    "returning": ("r", "blue"),
    "nest": ("n", "white"),
    "rebooting": ("b", "white"),
    "dead": ("x", "red"),
    "": ("?", "white"),
}
OTHER_COLOUR = "bright_white"
MAX_OTHER_STATES = 6  # a plugin's states in the legend (the robot table names every one)


def glyph_of(state: str, others: dict[str, str]) -> tuple[str, str]:
    """A state's glyph and colour; a state of a plugin's own is drawn as its first letter
    (``?`` if that is no ASCII letter) and noted in ``others``."""
    if state in GLYPHS:
        return GLYPHS[state]
    first = state[:1].lower()
    glyph = first if first.isascii() and first.isalpha() else "?"
    if state and len(others) < 64:  # bounded, whatever states a hostile robot sends
        others[state] = glyph
    return glyph, OTHER_COLOUR


# control characters (raw ANSI escapes among them) and bidi overrides, escaped wherever a
# string from the wire is drawn; rich's markup is never parsed in them either (Text, not str)
UNSAFE = re.compile("[\x00-\x1f\x7f-\x9f\u061c\u200b-\u200f\u202a-\u202e\u2066-\u2069]")


def plain(value) -> str:
    """A wire string made safe to draw: every control or bidi character as an escape."""
    return UNSAFE.sub(lambda m: f"\\u{ord(m.group()):04x}", str(value))


HEAT = ["grey7", "grey15", "grey23", "grey30", "grey37", "grey46", "grey54", "grey62"]


def render_map(state: DashState, width: int, height: int) -> Panel:
    """The arena: walls (the frame), nest, robots by state, resources, grid heat map, and
    below it the whole legend, wrapped to the panel's width at every arena size."""
    t = state.telemetry
    cols = max(8, width - 2)
    if t is None:
        return Panel(Text("waiting for the world ..."), title="arena", height=height)
    half = _arena_half(state)
    others: dict[str, str] = {}  # a plugin's own states: their first letter
    robots = [(r, *glyph_of("dead" if not r["alive"] else r["state"], others)) for r in state.robots()]
    heat = state.show_grid and state.grid is not None
    top = max((v + r for v, r in zip(state.grid["visits"], state.grid["reservations"])), default=0) if heat else 0
    sc = state.scenario
    walls = (sc.obstacles, sc.boundary) if sc is not None else ((), None)
    lines = textwrap.wrap(_legend(others, heat, top, bool(walls[0]) or walls[1] is not None), cols)
    legend = Text("\n".join(lines), style="dim")
    rows = max(4, height - 2 - len(lines))
    cells = [[(" ", "") for _ in range(cols)] for _ in range(rows)]

    def at(x: float, y: float):
        c = int((x + half) / (2 * half) * cols)
        r = int((half - y) / (2 * half) * rows)
        return min(max(r, 0), rows - 1), min(max(c, 0), cols - 1)

    bg = _heat_map(state.grid, rows, cols, half) if state.show_grid and state.grid is not None else None
    for r, c in obstacle_cells(*walls, rows, cols, half):
        cells[r][c] = ("█", "grey50")
    nr, nc = at(0.0, 0.0)
    cells[nr][nc] = ("N", "bold white")
    for x, y in t.get("resources", []):
        r, c = at(x, y)
        cells[r][c] = ("·", "green")
    for robot, glyph, colour in robots:
        r, c = at(robot["x"], robot["y"])
        cells[r][c] = (glyph.upper() if robot["carrying"] else glyph, f"bold {colour}")
    title = f"arena {2 * half:.0f} m" + ("  [g] grid on" if state.show_grid else "  [g] grid off")
    body = Text("\n").join([_drawn(cells, bg), legend])
    return Panel(body, title=title, height=height, padding=0)  # the map fills the frame


@functools.lru_cache(maxsize=8)
def obstacle_cells(obstacles: tuple, boundary, rows: int, cols: int, half: float) -> tuple[tuple[int, int], ...]:
    """The map's character cells an obstacle (protocol.obstacles) lies in or passes through,
    and those outside the boundary or on it."""
    if not obstacles and boundary is None:
        return ()
    w, h = 2 * half / cols, 2 * half / rows
    xs = -half + (np.arange(cols) + 0.5) * w
    ys = half - (np.arange(rows) + 0.5) * h
    z = (xs[None, :] + 1j * ys[:, None]).ravel()  # row by row, as the map is drawn
    shapes = Obstacles(obstacles, boundary)
    hit = shapes.inside(z) | (shapes.gap(z) <= max(w, h) / 2)
    return tuple((int(k) // cols, int(k) % cols) for k in np.flatnonzero(hit))


def _legend(others: dict[str, str], heat: bool, top: int = 0, obstacles: bool = False) -> str:
    """Every mark the map draws: the nest, resources, each state's letter (upper case while
    carrying) and, with the grid on, what its shades mean, in counts."""
    if others:  # a plugin's run: its states, and the world's own
        states = [f"{g}={plain(s[:16])}" for s, g in sorted(others.items())][:MAX_OTHER_STATES] + ["x=dead"]
    else:  # the nest is N; a robot in it, n
        states = [f"{v[0]}={'in-nest' if k == 'nest' else k}" for k, v in GLYPHS.items() if k and k != "rebooting"]
    marks = ["N=nest", "·=resource", *states, "UPPER=carrying"]
    if obstacles:
        marks.append("█=obstacle")
    if heat:
        marks.append(f"shade: grid visits + reservations, 0 dark to {top} light")
    return " ".join(marks)


def _heat_map(g: dict, rows: int, cols: int, half: float) -> list[list[str]]:
    """The background colour of each character cell: its grid cell's visits and reservations."""
    n = g["n"]
    counts = [v + r for v, r in zip(g["visits"], g["reservations"])]
    top = max(counts) or 1
    bg = [[""] * cols for _ in range(rows)]
    for r in range(rows):
        for c in range(cols):
            x = -half + (c + 0.5) / cols * 2 * half
            y = half - (r + 0.5) / rows * 2 * half
            ix = min(int((x + half) / g["cell_m"]), n - 1)
            iy = min(int((y + half) / g["cell_m"]), n - 1)
            bg[r][c] = HEAT[counts[ix * n + iy] * (len(HEAT) - 1) // top]
    return bg


def _drawn(cells: list[list[tuple[str, str]]], bg: list[list[str]] | None) -> Text:
    text = Text()
    for r, row in enumerate(cells):
        for c, (ch, style) in enumerate(row):
            if bg is not None:
                style = f"{style} on {bg[r][c]}".strip()
            text.append(ch, style=style or None)
        if r < len(cells) - 1:
            text.append("\n")
    return text


def _arena_half(state: DashState) -> float:
    g = state.grid
    if g is not None:
        return g["n"] * g["cell_m"] / 2
    pts = [abs(v) for r in state.robots() for v in (r["x"], r["y"])]
    return max([7.0] + pts)


# When each tenth of the resources is in, as a share of the run's end: the median over
# Experiment II's committed runs (experiments/paper/results/exp2_tenths.parquet, 180 runs;
# tests/test_dashboard.py recomputes it). The last tenth takes a third of a run.
RUN_SHAPE = (0.06, 0.10, 0.14, 0.19, 0.24, 0.30, 0.38, 0.47, 0.64, 1.0)


def expected_end_s(time_s: float, done: int, total: int) -> float | None:
    """When the run should end: now over the share of a typical run that the resources
    delivered so far stand for (docs/dashboard.md gives its measured accuracy)."""
    if not 0 < done < total or time_s <= 0:
        return None
    k = done / total * 10  # tenths delivered, interpolated along the typical shape
    lo = int(k)
    share = (RUN_SHAPE[lo - 1] if lo else 0.0) + (k - lo) * (RUN_SHAPE[lo] - (RUN_SHAPE[lo - 1] if lo else 0.0))
    return time_s / share


def _eta(time_s: float, done: int, total: int, scenario) -> str:
    """The estimated simulated time to go; a run whose estimated end lies past its time
    limit (when the dashboard knows it) is said to be on course to be censored."""
    end = expected_end_s(time_s, done, total)
    if end is None:
        return ""
    limit = scenario.time_limit_s if scenario is not None else None
    if limit is not None and end > limit:
        return f"  on course to stop at the time limit, {limit:,.0f} s (est. end {end:,.0f} s)"
    return f"  ~{end - time_s:,.0f} sim s to go (est.)"


def render_progress(state: DashState) -> Panel:
    if state.telemetry is None:  # not a made-up 0/1 before the world has said anything
        return Panel(Text("waiting for the world's first telemetry ..."), title="collection")
    t = state.telemetry
    done, total = t["delivered"], max(1, t["total"])
    factor = t["time_s"] / t["wall_s"] if t.get("wall_s") else 0.0
    eta = "" if state.done else _eta(t["time_s"], done, total, state.scenario)
    tenths = "  ".join(f"{k * 10}%:{state.tenths[k]:.0f}" for k in sorted(state.tenths))
    pace = f"replay at {state.replay_speed:g}x simulated time" if state.replay_speed else f"{factor:,.0f}x real time"
    status = ("   DONE" if state.done else "") + ("   end of the trace: q quits" if state.ended else "")
    # first: a long line loses its end
    paused = (
        ("PAUSED (p resumes)   " if state.replay_speed else "PAUSED: the run goes on (p resumes)   ")
        if state.paused
        else ""
    )
    keys = "q quit · p pause · g grid" + (" · n step · ] [ seek 60 s · + / - speed" if state.replay_speed else "")
    sc = state.scenario
    if sc is not None and sc.params.world.respawn != "none":  # a run of fixed time: its rate
        minutes, limit = t["time_s"] / 60, sc.time_limit_s
        rate = f"{done / minutes:.2f} a minute" if minutes > 0 else "-"
        # the tenths are of the first ``total`` deliveries: with resources coming back, a
        # trial has no last one
        first = f"the first {t['total']} deliveries, each tenth at: " + tenths if tenths else ""
        body = Group(
            Text(
                f"{paused}delivered {done} ({rate}; they come back)   t = {t['time_s']:,.0f} of {limit:,.0f} s   {pace}"
            ),
            Text(first or f"no tenth of the first {t['total']} deliveries yet", style="dim"),
            ProgressBar(total=limit, completed=min(t["time_s"], limit), width=None),
        )
        return Panel(body, title="replay: " + plain(state.run) if state.replay_speed else "collection", subtitle=keys)
    share = f"{done * 100 // total}%"  # floored: 43 of 48 is 89 %, not 90
    body = Group(
        Text(f"{paused}delivered {done}/{total} ({share})   t = {t['time_s']:,.0f} s   {pace}{eta}{status}"),
        Text(tenths or "no tenth reached yet", style="dim"),
        ProgressBar(total=total, completed=done, width=None),
    )
    return Panel(body, title="replay: " + plain(state.run) if state.replay_speed else "collection", subtitle=keys)


def render_robots(state: DashState, max_rows: int, width: int = 80) -> Panel:
    """The robot table; with many robots, the dead and the silent come first."""
    robots = state.robots()
    pids = {int(k): v for k, v in state.procs.get("robots", {}).items()}
    robots.sort(key=lambda r: (r["alive"], -r["heard"], r["id"]))
    table = Table(expand=True, box=None, pad_edge=False, padding=(0, 1, 0, 0))
    wide = width >= 60
    cols = (
        ("id", "pid", "state", "load", "trips", "queue", "MiB", "heard ago", "up")
        if wide
        else ("id", "state", "load", "trips", "q", "up")
    )
    for col in cols:
        table.add_column(col, justify="left" if col in ("state", "up") else "right", no_wrap=True)
    shown = robots[: max(1, max_rows)]
    for r in sorted(shown, key=lambda r: r["id"]) if len(robots) <= max_rows else shown:
        pid, rss = pids.get(r["id"], (None, None))
        up = "[green]yes" if r["alive"] else "[red]dead"
        load = "1" if r["carrying"] else ""
        if wide:
            table.add_row(
                str(r["id"]),
                str(pid or "-"),
                Text(plain(r["state"] or "-")),
                load,
                str(r["trips"]),
                str(r["queue"]),
                f"{rss:.0f}" if rss else "-",
                f"{r['heard']:.1f}s",
                up,
            )
        else:
            table.add_row(str(r["id"]), Text(plain(r["state"] or "-")[:9]), load, str(r["trips"]), str(r["queue"]), up)
    more = len(robots) - len(shown)
    title = f"robots ({len(robots)})" + (f", {more} more not shown" if more > 0 else "")
    if wide:
        title += " · heard ago: wall seconds"  # the world's clock would read other seconds
    return Panel(table, title=title)


def render_server(state: DashState) -> Panel:
    g = state.grid
    if g is None:
        return Panel(Text("no grid snapshot yet"), title="server")
    c = g["counters"]
    counts = [v + r for v, r in zip(g["visits"], g["reservations"])]
    covered = sum(1 for v in g["visits"] if v) / max(1, len(g["visits"]))
    rejected = {k.split(".", 1)[1]: v for k, v in c.items() if k.startswith("rejected.")}
    lines = [
        f"uploads accepted {c.get('uploads.accepted', 0)}  duplicates "
        f"{c.get('uploads.duplicate', 0)}  rejected {c.get('rejected', 0)}",
        "  ".join(f"{plain(k)} {v}" for k, v in sorted(rejected.items())) or "no rejections",
        f"grid {g['n']}x{g['n']}: min {min(counts)} max {max(counts)} coverage {covered:.0%}",
        f"blocks {c.get('blocks', 0)}  pheromone waypoints {len(g['waypoints'])}",
    ]
    return Panel(Text("\n".join(lines)), title="server")


def render_network(state: DashState) -> Panel:
    t = state.telemetry or {}
    c = t.get("counters", {})
    r = state.rates
    lines = [
        f"wake {r.get('wakes', 0):6.0f}/s   cmd {r.get('cmds', 0):6.0f}/s",
        f"wake->answer p50 {c.get('latency_p50_ms', 0):.1f} ms  p99 {c.get('latency_p99_ms', 0):.1f} ms",
        f"stalls {c.get('stalls', 0)}  late {c.get('late', 0)}  deaths {c.get('deaths', 0)}  "
        f"rejected {c.get('rejected.cmd', 0)}"
        + (f"  dropped here {sum(state.rejected.values())}" if state.rejected else ""),
    ]
    return Panel(Text("\n".join(lines)), title="network")


def render_events(state: DashState, max_rows: int) -> Panel:
    rows = sorted(list(state.events)[-max(1, max_rows) :], key=lambda e: e[0])  # in simulated time
    text = Text("\n".join(f"{t:7.0f}s  {plain(what)}" for t, what in rows) or "no events yet")
    return Panel(text, title="events")


def render_dashboard(state: DashState, width: int, height: int) -> Layout:
    """The whole screen, laid out for the terminal's size (80 x 24 and up)."""
    layout = Layout()
    top = 5
    body = max(12, height - top)
    layout.split_column(Layout(render_progress(state), name="progress", size=top), Layout(name="body", size=body))
    map_w = max(30, min(width * 9 // 20, body * 2 + 2))
    side_w = max(30, width - map_w)
    layout["body"].split_row(
        Layout(render_map(state, map_w, body), name="map", size=map_w), Layout(name="side", size=side_w)
    )
    server_h, network_h = 6, 5
    events_h = max(0, min(10, body - server_h - network_h - 8))
    robots_h = body - server_h - network_h - events_h
    parts = [
        Layout(render_robots(state, robots_h - 3, side_w), name="robots", size=robots_h),
        Layout(render_server(state), name="server", size=server_h),
        Layout(render_network(state), name="network", size=network_h),
    ]
    if events_h >= 3:
        parts.append(Layout(render_events(state, events_h - 2), name="events", size=events_h))
    layout["side"].split_column(*parts)
    return layout


def render_summary(record: dict) -> Table:
    """The run record in human form, for the end of a run."""
    table = Table(title="run summary", show_header=False)
    table.add_column(style="bold")
    table.add_column()
    for k, v in summary_lines(record):
        table.add_row(k, v)
    c = record.get("counters", {})
    p = record.get("processes", {})
    hosts = record.get("robot_hosts")  # a run over several hosts: the world's host has no robot
    robots = f"{len(hosts)} robots on {len(set(hosts.values()))} hosts" if hosts else f"{p.get('robots', '-')} robots"
    table.add_row(
        "processes",
        f"{robots}, restarts {p.get('robot_restarts', 0)}, server restarts {p.get('server_restarts', 0)}",
    )
    table.add_row(
        "messages", f"{c.get('wakes', 0):,} wakes, {c.get('stalls', 0)} stalls, p99 {c.get('latency_p99_ms', '-')} ms"
    )
    sec = record.get("security")
    if sec is not None:
        table.add_row(
            "security",
            "per-process credentials, access rules on"
            if sec.get("authentication") and sec.get("access_control")
            else "[bold red]OFF (--insecure)[/]: any process could have altered this run",
        )
    for f in record.get("brain_faults", [])[:3]:  # the record lists them all
        said = f"robot {f['robot']} at tick {f['tick']}: {f['kind']}: {f['cause']}"
        table.add_row("[bold red]brain failed[/]", Text(plain(said)))
    audit = record.get("audit")
    if audit is not None:
        table.add_row("audit", audit_line(audit))
    if p.get("monitor_failures"):
        table.add_row("monitor", Text(plain(f"failed, the run went on: {p['monitor_failures'][0]}")))
    if "tick_lag_max_ms" in c:  # paced: whether the clock kept its speed
        table.add_row(
            "paced clock",
            f"ticks up to {c['tick_lag_max_ms']:,.1f} ms behind schedule (p99 {c['tick_lag_p99_ms']:,.1f} ms)",
        )
    if "machine_busy_pct" in c:  # whether the machine had a core to spare
        table.add_row(
            "machine",
            f"{c['machine_cores']} cores: {c['machine_busy_peak_pct']:.0f} % "
            f"busy at the busiest 0.25 s, {c['machine_busy_pct']:.0f} % "
            "over the run",
        )
    return table


def audit_line(audit: dict[str, Any]) -> str:
    """The store against what was acknowledged, and against each robot's own count."""
    stored, own = audit.get("stored_visits", 0), audit.get("own_acked_visits", 0)
    unverified = len(audit.get("unverified_boots", []))
    counts = f"{stored:,} visits stored, {own:,} acknowledged to the robots by their own count"
    if unverified:
        counts += f" ({unverified} boot{'s' if unverified > 1 else ''} without a result file, unverified)"
    if audit["ok"]:
        return f"ok: {counts}"
    wrong = [
        what
        for what, bad in (
            ("the grid disagrees with the acknowledged visits", not audit["grid"]),
            ("the store's cells disagree with its ledger", not audit.get("cells", True)),
            (f"{audit['unbound_uploads']} uploads of unbound boots", audit["unbound_uploads"]),
            (f"{audit['duplicate_uploads']} stored twice", audit["duplicate_uploads"]),
            (f"excess visits by robot {audit.get('excess_visits')}", audit.get("excess_visits")),
            (f"acknowledged visits lost by robot {audit.get('lost_visits')}", audit.get("lost_visits")),
        )
        if bad
    ]
    return f"[bold red]FAILED[/]: {'; '.join(wrong)}; {counts}"


def _completion(record: dict[str, Any]) -> str:
    if record["completion_time_s"] is not None:
        return f"{record['completion_time_s']:,.1f} s"
    if record.get("interrupted"):
        return f"interrupted at {record['sim_time_s']:,.0f} s (simulated): the record of so far"
    return f"censored at {record['time_limit_s']:,.0f} s"


def _collection_lines(record: dict[str, Any]) -> list[tuple[str, str]]:
    if "deliveries_per_min" not in record:
        return [("collected", f"{record['collected']} / {record['resources']}"), ("completion", _completion(record))]
    came = f"{record['respawned']:,} came back ({record['respawn']})"
    if record.get("arrivals_dropped"):
        came += f", {record['arrivals_dropped']:,} arrivals found no free slot"
    return [
        ("delivered", f"{record['collected']:,} in {record['sim_time_s']:,.0f} s (simulated); {came}"),
        ("rate", f"{record['deliveries_per_min']:.2f} a minute, {record['deliveries_per_min_per_robot']:.3f} a robot"),
    ]


def summary_lines(record: dict[str, Any]) -> list[tuple[str, str]]:
    rows = [
        (
            "scenario",
            f"{record['algorithm']} ({record['preset']}), {record['robots']} robots, "
            f"{record['arena_m']:g} m, {record['resources']} {record['distribution']}, "
            f"seed {record['seed']}",
        ),
        *_collection_lines(record),
        (
            "each 10 %" if "deliveries_per_min" not in record else f"each 10 % of the first {record['resources']}",
            "  ".join("-" if t is None else f"{t:.0f}" for t in record["fraction_times_s"]),
        ),
        ("distance", f"{record['distance_m']:,.1f} m"),
        (
            "speed",
            f"{record['sim_time_s'] / max(record['wall_s'], 1e-9):,.0f} x real time ({record['wall_s']:.2f} s wall)",
        ),
    ]
    return rows
