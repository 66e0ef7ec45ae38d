"""`forage plot`: a trace of `forage up --trace` as a picture and a film of the arena.

The picture holds the whole run: each robot's trajectory, the resources where they lay
(coloured by when they were collected; hollow if never), the nest, the visitation
grid's final heat map, a legend and a 1 m scale. The film shows the robots and the
resources left frame by frame, with the simulated time on each. A long trace renders
in bounded time and memory: at most ``MAX_SAMPLES`` telemetry frames are kept while it
is read (every other one is dropped, and the keeping interval doubled, each time that
many are held), and a film has at most ``frames`` frames, evenly spaced in simulated
time.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dashboard.replay import trace_scenario
from dashboard.series import messages

MAX_SAMPLES = 4000  # telemetry frames kept of a trace, whatever its length
MAX_GRIDS = 200  # grid snapshots kept, for the film's heat map
TRAIL = 12  # a robot's trail in the film: its last this many samples
NEST_RADIUS_M = 0.25  # the default scenario's, for a trace that does not name its scenario
ROBOT_COLOURS = "tab20"


@dataclass
class Run:
    """What a trace shows, sampled: times, poses, the resources left, the last grid."""

    times: list[float] = field(default_factory=list)
    poses: list[np.ndarray] = field(default_factory=list)  # per sample: robots x (x, y, carrying)
    left: list[np.ndarray] = field(default_factory=list)  # per sample: the resources still out
    delivered: list[int] = field(default_factory=list)
    total: int = 0
    grid: dict | None = None
    first_resources: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    gone_at: np.ndarray = field(default_factory=lambda: np.zeros(0))  # each first resource: when it went
    grids: list[tuple[float, np.ndarray]] = field(default_factory=list)  # (time, visits + reservations), sampled
    scenario: Any = None  # the trace's own (its first frame), if it names one
    cut_off: int = 0  # bytes of a frame left at the end: a trace cut short
    frames: int = 0  # telemetry frames read (before sampling)

    @property
    def nest_radius_m(self) -> float:
        return self.scenario.params.world.nest_radius_m if self.scenario is not None else NEST_RADIUS_M

    @property
    def name(self) -> str:
        """The run as a title names it: algorithm, swarm, resources and seed."""
        sc = self.scenario
        if sc is None:
            return ""
        return f"{sc.algorithm}, {sc.robots} robots, {sc.resources} resources ({sc.distribution}), seed {sc.seed}"

    @property
    def half(self) -> float:
        if self.grid is not None:
            return self.grid["n"] * self.grid["cell_m"] / 2
        pts = [np.abs(p[:, :2]).max() for p in self.poses if len(p)] + [np.abs(self.first_resources).max(initial=1)]
        return float(max(pts)) + 0.5


def read(path: str) -> Run:
    """A trace, decoded through the codec as the dashboard decodes it, sampled to at most
    MAX_SAMPLES telemetry frames."""
    run, gap, last = Run(scenario=trace_scenario(path)), 0.0, None  # gap: least simulated time between kept frames
    cut: list[int] = []
    for _, kind, msg in messages(path, cut):
        if kind == "grid":
            run.grid = msg
            _keep_grid(run, msg)
        if kind != "telemetry":
            continue
        res = np.array(msg["resources"], dtype=float).reshape(-1, 2)
        if not run.times:
            run.first_resources, run.total = res, msg["total"]
            run.gone_at = np.full(len(res), np.nan)
        _note_gone(run, res, msg["time_s"])
        last, run.frames = msg, run.frames + 1
        if len(run.times) and msg["time_s"] - run.times[-1] < gap and not msg["done"]:
            continue
        _keep(run, msg, res)
        if len(run.times) >= MAX_SAMPLES:  # halve what is held, and keep as sparsely from now on
            for name in ("times", "poses", "left", "delivered"):
                setattr(run, name, getattr(run, name)[::2])
            gap = (run.times[-1] - run.times[0]) / (len(run.times) - 1)
    if last is not None and (not run.times or run.times[-1] != last["time_s"]):
        _keep(run, last, np.array(last["resources"], dtype=float).reshape(-1, 2))
    if not run.times:
        raise ValueError(f"{path}: the trace holds no telemetry")
    run.cut_off = cut[0] if cut else 0
    return run


def _keep_grid(run: Run, msg: dict) -> None:
    """The grid as of the last telemetry frame read, at most MAX_GRIDS of them (every other
    dropped when that many are held): the film's heat map."""
    at = run.times[-1] if run.times else 0.0
    counts = (np.array(msg["visits"]) + np.array(msg["reservations"])).reshape(msg["n"], msg["n"]).T
    if run.grids and run.grids[-1][0] == at:
        run.grids[-1] = (at, counts)
    else:
        run.grids.append((at, counts))
    if len(run.grids) > MAX_GRIDS:
        run.grids = run.grids[::2] + ([run.grids[-1]] if len(run.grids) % 2 == 0 else [])


def _keep(run: Run, msg: dict, res: np.ndarray) -> None:
    rows = [(r[0], r[1], float(r[4])) for r in msg["robots"]]
    run.times.append(msg["time_s"])
    run.poses.append(np.array(rows, dtype=float).reshape(-1, 3))
    run.left.append(res)
    run.delivered.append(msg["delivered"])


def _note_gone(run: Run, res: np.ndarray, t: float) -> None:
    """Mark the first layout's resources no longer among those left (picked up) at ``t``."""
    waiting = np.isnan(run.gone_at)
    if not waiting.any():
        return
    if len(res) == 0:
        run.gone_at[waiting] = t
        return
    d = np.min(np.linalg.norm(run.first_resources[waiting][:, None, :] - res[None, :, :], axis=2), axis=1)
    idx = np.flatnonzero(waiting)[d > 1e-3]
    run.gone_at[idx] = t


def picture(run: Run, out: str | Path, size_in: float = 8.0, dpi: int = 120) -> Path:
    """The whole run in one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    half = run.half
    fig, ax = plt.subplots(figsize=(size_in * 1.25, size_in), dpi=dpi, layout="constrained")
    if run.grid is not None:
        g = run.grid
        counts = (np.array(g["visits"]) + np.array(g["reservations"])).reshape(g["n"], g["n"]).T
        im = ax.imshow(counts, origin="lower", extent=(-half, half, -half, half), cmap="Greys", alpha=0.55)
        bar = fig.colorbar(im, ax=ax, shrink=0.7, label="grid: visits + reservations (the run's last)")
        bar.locator = MaxNLocator(integer=True)  # counts: no half ticks
        bar.update_ticks()
    paths = np.stack([p[:, :2] for p in run.poses if len(p) == len(run.poses[0])], axis=1)  # robots x t x 2
    cmap = plt.get_cmap(ROBOT_COLOURS)
    for i, track in enumerate(paths):
        ax.plot(track[:, 0], track[:, 1], lw=0.6, alpha=0.7, color=cmap(i % cmap.N))
        # each robot keyed by its id where it ended
        colour = cmap(i % cmap.N)
        key = {"boxstyle": "circle,pad=0.2", "fc": "white", "ec": colour, "lw": 1.0}
        ax.annotate(str(i), track[-1], fontsize=7, ha="center", va="center", bbox=key, zorder=6)
    ax.plot([], [], lw=1, color=cmap(0), label="robot trajectories (ids where they ended)")
    res, gone = run.first_resources, run.gone_at
    took = ~np.isnan(gone)
    if took.any():
        sc = ax.scatter(
            *res[took].T, c=gone[took], cmap="viridis", s=22, marker="o", label="resource (by collection time)"
        )
        fig.colorbar(sc, ax=ax, shrink=0.7, label="collected at (simulated s)")
    if (~took).any():
        ax.scatter(*res[~took].T, s=26, facecolors="none", edgecolors="green", label="resource never collected")
    draw_obstacles(ax, run.scenario, label="obstacles")
    # the nest above the trajectories that cross it
    ax.add_patch(
        plt.Circle((0, 0), run.nest_radius_m, facecolor="red", edgecolor="black", alpha=0.8, zorder=5, label="nest")
    )
    x0, x1, y0, y1 = view(run)
    ax.plot([x1 - 1.3, x1 - 0.3], [y0 + 0.3] * 2, color="black", lw=3)
    ax.text(x1 - 0.8, y0 + 0.45, "1 m", ha="center", fontsize=9)
    ax.set(xlim=(x0, x1), ylim=(y0, y1), aspect="equal", xlabel="x (m)", ylabel="y (m)")
    ax.set_title(title(run))
    ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
    out = Path(out)
    fig.savefig(out)
    plt.close(fig)
    return out


def view(run: Run) -> tuple[float, float, float, float]:
    """What a picture shows (x0, x1, y0, y1): the arena's square, or its boundary's extent
    with a little room around it."""
    sc, h = run.scenario, run.half
    if sc is None or sc.boundary is None:
        return -h, h, -h, h
    x0, y0, x1, y1 = sc.boundary.extent()
    pad = 0.5
    return max(-h, x0 - pad), min(h, x1 + pad), max(-h, y0 - pad), min(h, y1 + pad)


def draw_obstacles(ax, scenario, label: str | None = None) -> None:
    """The scenario's obstacles (protocol.obstacles), solid, above the grid's heat map; and
    what lies outside its boundary, shaded, the boundary's edge drawn."""
    import matplotlib.patches as patches
    from matplotlib.path import Path as Outline

    if scenario is not None and scenario.boundary is not None:
        h = scenario.arena_m / 2
        square = [(-h, -h), (h, -h), (h, h), (-h, h), (-h, -h)]
        inner = list(reversed(scenario.boundary.points)) + [scenario.boundary.points[-1]]
        codes = [Outline.MOVETO] + [Outline.LINETO] * 3 + [Outline.CLOSEPOLY]
        codes += [Outline.MOVETO] + [Outline.LINETO] * (len(inner) - 2) + [Outline.CLOSEPOLY]
        outside = Outline(square + inner, codes)
        ax.add_patch(patches.PathPatch(outside, facecolor="silver", edgecolor="black", lw=1.2, zorder=4))
    for k, o in enumerate(scenario.obstacles if scenario is not None else ()):
        style = {"facecolor": "dimgrey", "edgecolor": "black", "lw": 0.8, "zorder": 4}
        style["label"] = label if k == 0 else None
        if o.kind == "circle":
            ax.add_patch(patches.Circle(o.points[0], o.radius, **style))
        else:
            ax.add_patch(patches.Polygon(o.points, closed=True, **style))


def title(run: Run) -> str:
    """What a picture says of its run: which, how far it got, and if its trace was cut short."""
    got = f"{run.delivered[-1]}/{run.total} collected by t = {run.times[-1]:,.0f} s (simulated)"
    cut = " (trace cut short)" if run.cut_off else ""
    return f"{run.name}\n{got}{cut}" if run.name else got + cut


def film(run: Run, out: str | Path, frames: int = 100, fps: int = 10, size_in: float = 6.0) -> Path:
    """The run frame by frame: GIF, or MP4 when ``out`` ends in .mp4 and ffmpeg exists.
    Each frame: the grid's heat map as of then, the resources still out (coloured as in
    the picture: by when they will be collected, hollow if never), each robot with its
    id and its trail, and the time and count above the arena."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter

    out = Path(out)
    if out.suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise ValueError(f"{out}: an MP4 needs ffmpeg, which is not installed here (write a .gif)")
    times = np.array(run.times)
    picks = np.unique(np.searchsorted(times, np.linspace(times[0], times[-1], max(2, frames))))
    picks = picks[picks < len(times)]
    half = run.half
    fig, ax = plt.subplots(figsize=(size_in, size_in * 1.08), dpi=80, layout="constrained")
    x0, x1, y0, y1 = view(run)
    ax.set(xlim=(x0, x1), ylim=(y0, y1), aspect="equal", xlabel="x (m)", ylabel="y (m)")
    top = max((int(c.max()) for _, c in run.grids), default=1) or 1
    heat = ax.imshow(
        np.zeros((1, 1)), origin="lower", extent=(-half, half, -half, half), cmap="Greys", alpha=0.45, vmin=0, vmax=top
    )
    ax.add_patch(plt.Circle((0, 0), run.nest_radius_m, facecolor="red", edgecolor="black", alpha=0.8, zorder=5))
    draw_obstacles(ax, run.scenario)
    gone, res = run.gone_at, run.first_resources
    later = ax.scatter([], [], s=16, c=[], cmap="viridis", vmin=0, vmax=max(times[-1], 1), label="resources left")
    never = ax.scatter([], [], s=18, facecolors="none", edgecolors="green")
    cmap = plt.get_cmap(ROBOT_COLOURS)
    n = len(run.poses[0]) if run.poses else 0
    trails = [ax.plot([], [], lw=1.0, alpha=0.6, color=cmap(r % cmap.N))[0] for r in range(n)]
    bots = ax.scatter([], [], s=34, edgecolors="black", zorder=6, label="robots (orange edge: carrying)")
    ids = [ax.text(0, 0, str(r), fontsize=7, zorder=7, ha="left", va="bottom") for r in range(n if n <= 32 else 0)]
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    head = run.name + "\n" if run.name else ""

    def draw(k):
        i = picks[k]
        t = run.times[i]
        grid = next((c for at, c in reversed(run.grids) if at <= t), None)
        heat.set_data(grid if grid is not None else np.zeros((1, 1)))
        out_still = np.isnan(gone) | (gone > t)
        coloured = out_still & ~np.isnan(gone)
        later.set_offsets(res[coloured] if coloured.any() else np.zeros((0, 2)))
        later.set_array(gone[coloured])
        hollow = np.isnan(gone)
        never.set_offsets(res[hollow] if hollow.any() else np.zeros((0, 2)))
        p = run.poses[i]
        same = [q for q in run.poses[max(0, i - TRAIL) : i + 1] if len(q) == len(p)]
        for r, line in enumerate(trails[: len(p)]):
            line.set_data([q[r, 0] for q in same], [q[r, 1] for q in same])
        bots.set_offsets(p[:, :2] if len(p) else np.zeros((0, 2)))
        bots.set_facecolor([cmap(r % cmap.N) for r in range(len(p))])
        bots.set_edgecolor(["tab:orange" if c else "black" for c in p[:, 2]] if len(p) else [])
        for r, label in enumerate(ids[: len(p)]):
            label.set_position((p[r, 0] + 0.08, p[r, 1] + 0.08))
        ax.set_title(f"{head}t = {t:,.0f} s   {run.delivered[i]}/{run.total} collected", fontsize=9)
        return [heat, later, never, bots, *trails, *ids]

    anim = FuncAnimation(fig, draw, frames=len(picks), blit=False)
    writer = FFMpegWriter(fps=fps) if out.suffix == ".mp4" else PillowWriter(fps=fps)
    anim.save(out, writer=writer)
    plt.close(fig)
    return out
