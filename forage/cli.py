"""The ``forage`` command line: sim, up, demo, params, sweep, report, check-controller,
check-server, dash, host, certs."""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from pathlib import Path
from typing import Any

from forage.hosts import add_host_commands
from forage.options import Parser, above, add_scenario_options, new_file, scenario_from_args
from forage.trace_commands import add_plot_command, add_series_command
from forage.up import add_up_command, needs_samples, said_brain_faults, wrote_series
from forage.watch import add_dash_commands, add_echo_command
from protocol.scenario import PRESETS, ScenarioError, parameter_doc, parameter_names


def print_summary(record: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    from dashboard.render import summary_lines

    table = Table(show_header=False, box=None, pad_edge=False)
    table.add_column(style="bold")
    table.add_column()
    for k, v in summary_lines(record):
        table.add_row(k, v)
    Console().print(table)


def cmd_sim(args: argparse.Namespace) -> int:
    from experiments.engine import run_trial

    scenario = scenario_from_args(args)
    needs_samples("forage sim", args, scenario)
    if args.json:
        record = run_trial(scenario, trace=args.trace)
        wrote_series(args, record)
        print(json.dumps(record))
        return said_brain_faults("forage sim", record)
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total} delivered"),
        TextColumn("t = {task.fields[sim]:,.0f} s"),
        TimeElapsedColumn(),
        transient=True,
    ) as bar:
        task = bar.add_task(scenario.algorithm, total=scenario.resources, sim=0.0)
        dt = scenario.params.world.tick_s

        def progress(tick: int, delivered: int) -> None:
            bar.update(task, completed=delivered, sim=tick * dt)

        record = run_trial(scenario, progress=progress, trace=args.trace)
    wrote_series(args, record)
    print_summary(record)
    return said_brain_faults("forage sim", record)


UNITS = {"s": "s", "m": "m", "mps": "m/s", "rps": "rad/s", "rad": "rad", "deg": "deg", "per_deg": "cm/deg"}


def _unit(name: str) -> str:
    """A parameter's unit, as its name's suffix says (speed_mps: m/s); '' for counts and flags."""
    key = name.partition(".")[2]
    for suffix in sorted(UNITS, key=len, reverse=True):
        if key.endswith("_" + suffix):
            return UNITS[suffix]
    return ""


def cmd_params(args: argparse.Namespace) -> int:
    from central_server import strategies
    from protocol.scenario import resolve_params
    from robot_agent.registry import installed, resolve

    declared = resolve(args.algorithm).declared if args.algorithm else ()
    served = strategies.resolve(args.server).declared if args.server else ()
    preset = resolve_params(args.preset, {})
    print(f"{'parameter':34} {args.preset + ' value':>14}  {'unit':6}  meaning")
    marked = 0
    for name in parameter_names():
        default, doc = parameter_doc(name)
        group, key = name.split(".", 1)
        value = getattr(getattr(preset, group), key)
        mark = "*" if value != default else " "  # the preset's own value, not the field's default
        marked += mark == "*"
        print(f"{name:34} {value!r:>13}{mark}  {_unit(name):6}  {doc}")
    for group, params in (("plugin", declared), ("strategy", served)):
        for p in params:
            bounds = f" [{p.lo}, {p.hi}]" if p.lo is not None else ""
            choices = f" ({' | '.join(map(str, p.choices))})" if p.choices else ""
            print(f"{group + '.' + p.name:34} {p.default!r:>13}   {'':6}  {p.help}{bounds}{choices}")
    if marked:
        print(f"\n*: the {args.preset} preset's value, not the parameter's own default")
    if not args.algorithm:
        print(f"\ncontrollers: {', '.join(installed())} (--algorithm NAME adds a plugin's own plugin.* parameters)")
    if not args.server:
        names = ", ".join(strategies.SERVERS.installed())
        print(f"server strategies: {names} (--server NAME adds a plugin's own strategy.* parameters)")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """The main job: a local multi-process deployment of the default scenario."""
    up = build_parser().parse_args(["up"])
    return up.func(up)


def cmd_sweep(args: argparse.Namespace) -> int:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from experiments.sweep import SweepInterrupted, run_sweep
    from experiments.sweep_file import load_sweep

    sweep = load_sweep(args.file)
    out = args.out or str(Path(args.file).with_suffix(".parquet"))
    ran = [0]
    # also when started with SIGINT ignored (a shell's background job, nohup): kill -INT
    # must still stop the sweep and keep its finished trials
    signal.signal(signal.SIGINT, signal.default_int_handler)
    with Progress(
        "[bold]{task.description}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), "ETA", TimeRemainingColumn()
    ) as bar:
        task = bar.add_task(sweep.name, total=None)

        def progress(done: int, total: int) -> None:
            ran[0] = total
            bar.update(task, completed=done, total=total, visible=total > 0)

        try:
            frame = run_sweep(
                sweep,
                out,
                workers=args.workers,
                harness=args.harness,
                dask=args.dask,
                progress=progress,
                flush_s=args.flush_s,
            )
        except SweepInterrupted as stop:
            bar.stop()
            print(f"forage sweep: {stop}", file=sys.stderr)
            return 130
    print(f"{len(frame)} rows in {out}" + ("" if ran[0] else " (every trial was there already: nothing to run)"))
    errors = frame["error"].dropna() if "error" in frame else []
    if len(errors):
        print(f"forage sweep: {len(errors)} trials failed (rerun to retry them); the first: {errors.iloc[0]}")
        return 1
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from rich.console import Console

    from experiments import fidelity, rate_report
    from experiments.report import ResultsError, report, rich_table

    try:
        table, out, made = report(args.results, args.out_dir, make_plots=not args.no_plots)
    except ResultsError as exc:
        print(f"forage report: {exc}", file=sys.stderr)
        return 2
    if args.over_time:
        import pandas as pd

        from experiments import measures

        try:
            series = measures.of_sweep(pd.concat([pd.read_parquet(p) for p in args.results], ignore_index=True))
            made += [measures.over_time(series, m, out / f"over_time_{m}.png") for m in args.over_time]
        except measures.SeriesError as exc:
            print(f"forage report: {exc}", file=sys.stderr)
            return 2
    show = fidelity.rich_table if "world" in table else rate_report.rich_table if "per_robot" in table else rich_table
    title = " + ".join(args.results)
    if "base" in table:  # unlike runs: a table each
        print(f"These runs hold {table['base'].nunique()} different scenarios: one table each, never pooled.")
        for name, sub in table.groupby("base", sort=False):
            Console().print(show(sub.drop(columns=["base", "files"]), f"{sub['files'].iloc[0]}: {name}"))
    else:
        Console().print(show(table, title))
    print(f"Markdown: {out / 'report.md'}; {len(made)} plots in {out}")
    return 0


def cmd_check_controller(args: argparse.Namespace) -> int:
    from rich.console import Console

    from experiments.controller_check import CHAOS, run_checks, small

    sc = small(args.name, args.seed)
    table, report = _check_table(f"forage check-controller {args.name}", args.quiet)
    rows = run_checks(sc, tuple(args.skip), report, plan=Path(args.faults or CHAOS), speed=args.speed)
    Console().print(table)
    return 0 if all(r.held for r in rows) else 1


def cmd_check_server(args: argparse.Namespace) -> int:
    from rich.console import Console

    from experiments.server_check import run_checks, scenario

    table, report = _check_table(f"forage check-server {args.name}", args.quiet)
    rows = run_checks(scenario(args.name, args.algorithm, args.seed), tuple(args.skip), report)
    Console().print(table)
    return 0 if all(r.held for r in rows) else 1


def _check_table(title: str, quiet: bool):
    """The checks' table, and the callback that adds a row (and says it, unless quiet)."""
    from rich.console import Console
    from rich.table import Table

    console = Console()
    table = Table(title=title, title_justify="left")
    for col in ("check", "holds", "seen", "s"):
        table.add_column(col, justify="right" if col == "s" else "left")

    def report(row, seconds: float) -> None:
        mark = "[green]yes[/]" if row.held else "[bold red]NO[/]"
        table.add_row(row.check, mark, row.seen, f"{seconds:.0f}")
        if not quiet:
            console.print(f"{row.check}: {'holds' if row.held else 'DOES NOT HOLD'} ({seconds:.0f} s)", highlight=False)

    return table, report


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="forage",
        description="swarm-forage: a foraging robot swarm emulated over Zenoh, one process per robot, "
        "or simulated in process. `forage demo` runs the main job; README.md and docs/ say the rest.",
    )
    parser.add_argument("--version", action="version", version=f"forage {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sim = sub.add_parser("sim", help="run one in-process trial and print its record")
    add_scenario_options(sim)
    sim.add_argument("--json", action="store_true", help="print exactly one JSON record")
    sim.add_argument(
        "--trace", metavar="FILE", type=new_file, help="also write the run as forage up --trace does (for replay, plot)"
    )
    sim.add_argument("--series", metavar="FILE", type=new_file, help="write the measures over time (world.sample_s)")
    sim.set_defaults(func=cmd_sim)
    params = sub.add_parser("params", help="list every parameter with its default")
    params.add_argument("--algorithm", metavar="NAME", help="also list this controller plugin's own parameters")
    params.add_argument("--server", metavar="NAME", help="also list this server strategy plugin's own parameters")
    params.add_argument("--preset", choices=PRESETS, default="paper", help="the values of this parameter preset")
    params.set_defaults(func=cmd_params)
    sweep = sub.add_parser("sweep", help="run a sweep file's trials (resumable)")
    sweep.add_argument("file")
    sweep.add_argument("--out", type=new_file, help="Parquet file (default: FILE with .parquet)")
    sweep.add_argument(
        "--workers",
        type=above(1, int, inclusive=True),
        default=os.cpu_count() or 1,
        help="trials at once, a process each",
    )
    sweep.add_argument(
        "--harness", choices=("inprocess", "distributed"), default="inprocess", help="where each trial runs"
    )
    sweep.add_argument("--dask", metavar="tcp://HOST:PORT", help="run on a Dask cluster")
    sweep.add_argument(
        "--flush-s",
        type=above(0, inclusive=True),
        default=5.0,
        help="write finished rows at least this often (0: each as it finishes)",
    )
    sweep.set_defaults(func=cmd_sweep)
    rep = sub.add_parser("report", help="statistics, tables and plots of results files")
    rep.add_argument("results", nargs="+", help="Parquet files read as one; ARGoS runs among them: compare simulators")
    rep.add_argument("--out-dir")
    rep.add_argument("--no-plots", action="store_true")
    rep.add_argument(
        "--over-time",
        metavar="MEASURE",
        action="append",
        default=[],
        help="also draw this measure over time for each group (a sweep with world.sample_s)",
    )
    rep.set_defaults(func=cmd_report)
    chk = sub.add_parser("check-controller", help="check a controller before trusting its results")
    chk.add_argument("name", help="a built-in, an installed plugin or package.module:Class")
    chk.add_argument("--seed", type=int, default=3)
    chk.add_argument(
        "--skip",
        action="append",
        default=[],
        metavar="CHECK",
        help="leave a check out (repeatable): api, repeatable, observations, memory, lockstep or paced",
    )
    chk.add_argument("--faults", metavar="FILE", help="the paced run's fault plan (default: deploy/faults/chaos.toml)")
    chk.add_argument("--speed", type=above(0), default=20.0, help="the paced run's K x real time")
    chk.add_argument("--quiet", action="store_true", help="only the table")
    chk.set_defaults(func=cmd_check_controller)
    srv = sub.add_parser("check-server", help="check a server strategy before trusting its results")
    srv.add_argument("name", help="a built-in, an installed plugin or package.module:Class")
    srv.add_argument("--algorithm", default="gcfa", help="the controller it serves (one that asks for blocks)")
    srv.add_argument("--seed", type=int, default=3)
    srv.add_argument(
        "--skip",
        action="append",
        default=[],
        metavar="CHECK",
        help="leave a check out (repeatable): api, repeatable, replies, state, restart or lockstep",
    )
    srv.add_argument("--quiet", action="store_true", help="only the table")
    srv.set_defaults(func=cmd_check_server)
    demo = sub.add_parser("demo", help="the main job on built-in defaults")
    demo.set_defaults(func=cmd_demo)
    add_up_command(sub, add_scenario_options)
    add_dash_commands(sub)
    add_plot_command(sub)
    add_series_command(sub)
    add_echo_command(sub)
    add_host_commands(sub)
    return parser


def _version() -> str:
    from protocol.provenance import provenance

    p = provenance()
    dirty = f" (dirty, diff {p['git_diff'][:8]})" if p["git_dirty"] else ""
    commit = f", commit {p['git_commit'][:10]}{dirty}" if p["git_commit"] else ""
    return f"{p['version']}{commit}"


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code = args.func(args)
        sys.stdout.flush()  # a reader gone before the last line: its BrokenPipeError here
        return code
    except BrokenPipeError:
        # the reader stopped (forage params | head): as Unix tools do, stop without a word,
        # with the status of a process that SIGPIPE ended; stdout goes nowhere so that
        # Python's own flush at exit does not complain either
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except ScenarioError as exc:
        print(f"forage: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file named on the command line that cannot be read
        where = exc.filename or (exc.args[0] if exc.args else "")
        print(f"forage {args.command}: {where}: {exc.strerror or 'cannot be read'}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
