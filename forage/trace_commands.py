"""``forage plot`` and ``forage series``: a recorded trace as a picture, a film or a table."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from forage.options import above, new_file

CUT_OFF = "{} bytes of a frame left: the run it recorded went on"
MAX_DPI = 1200  # a 10 x 8 inch picture at 1,200 dpi is already about 450 MB of pixels


def add_plot_command(sub) -> None:
    plot = sub.add_parser("plot", help="a picture (PNG) and a film (GIF, or MP4 with ffmpeg) of a recorded trace")
    plot.add_argument("trace", help="a trace of forage up --trace")
    plot.add_argument("--out", type=new_file, help="the picture (default: TRACE with .png)")
    plot.add_argument("--film", type=new_file, metavar="FILE", help="also a film: FILE.gif, or FILE.mp4 with ffmpeg")
    plot.add_argument("--frames", type=above(2, int, inclusive=True), default=100, help="the film's frames")
    plot.add_argument(
        "--dpi",
        type=above(20, int, inclusive=True, most=MAX_DPI),
        default=120,
        help="the picture's dots per inch",
    )
    plot.set_defaults(func=cmd_plot)


def cmd_plot(args: argparse.Namespace) -> int:
    from dashboard.plot import film, picture, read
    from dashboard.replay import TraceError

    try:
        run = read(args.trace)
        made = [picture(run, args.out or str(Path(args.trace).with_suffix(".png")), dpi=args.dpi)]
        if args.film:
            made.append(film(run, args.film, frames=args.frames))
    except (TraceError, ValueError) as exc:
        print(f"forage plot: {exc}", file=sys.stderr)
        return 2
    print(f"forage plot: {', '.join(map(str, made))} ({run.frames} telemetry frames of {run.times[-1]:,.0f} s)")
    if run.cut_off:
        print(f"forage plot: {args.trace}: cut off after t = {run.times[-1]:,.0f} s ({CUT_OFF.format(run.cut_off)})")
        return 1
    return 0


def add_series_command(sub) -> None:
    series = sub.add_parser(
        "series", help="a trace's time series as Parquet (one row per robot and frame), or a sweep's measures over time"
    )
    series.add_argument(
        "trace", help="a trace of forage up --trace, or a sweep's results (.parquet) with world.sample_s"
    )
    series.add_argument("--out", type=new_file, help="the Parquet file (default: TRACE with .parquet)")
    series.add_argument(
        "--every", type=above(0, inclusive=True), default=1.0, metavar="S", help="at most a frame per S simulated s"
    )
    series.set_defaults(func=cmd_series)


def cmd_series(args: argparse.Namespace) -> int:
    from dashboard.replay import TraceError
    from dashboard.series import robot_series

    if args.trace.endswith(".parquet"):
        return _measures(args)

    cut: list[int] = []
    try:
        frame = robot_series(args.trace, args.every, cut)
    except (TraceError, ValueError) as exc:
        print(f"forage series: {exc}", file=sys.stderr)
        return 2
    out = args.out or str(Path(args.trace).with_suffix(".parquet"))
    frame.to_parquet(out, index=False)
    robots, end = frame["robot"].nunique(), frame["time_s"].max()
    print(f"forage series: {out}: {len(frame):,} rows, {robots} robots, to t = {end:,.0f} s")
    if cut:
        print(f"forage series: {args.trace}: cut off after t = {end:,.0f} s ({CUT_OFF.format(cut[0])})")
        return 1
    return 0


def _measures(args: argparse.Namespace) -> int:
    """A sweep's results: their measures over time as one long table (experiments.measures)."""
    from experiments import measures

    try:
        frame = measures.read(args.trace)
    except (OSError, ValueError) as exc:
        print(f"forage series: {args.trace}: {exc}", file=sys.stderr)
        return 2
    out = args.out or str(Path(args.trace).with_suffix(".series.parquet"))
    frame.to_parquet(out, index=False)
    trials = frame["trial_key"].nunique() if "trial_key" in frame else 1
    print(f"forage series: {out}: {len(frame):,} samples of {trials} trials, to t = {frame['time_s'].max():,.0f} s")
    return 0
