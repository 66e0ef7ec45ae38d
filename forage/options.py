"""The scenario options every ``forage`` command takes, and the scenario they give."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from central_server import strategies
from protocol.scenario import DISTRIBUTIONS, PRESETS, Scenario, load_scenario, parse_assignment
from robot_agent.registry import check, typed

MIN_MEM_MIB = 128  # a robot's --mem-mib: below it, it cannot start its threads (docs/robot_memory.md)


class Parser(argparse.ArgumentParser):
    """Every forage parser: help shows defaults, and a bad argument is its error line
    first, then where the usage is (not five lines of usage above it)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", DefaultsShown)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n(usage: {self.prog} --help)\n")


class DefaultsShown(argparse.HelpFormatter):
    """Help with each option's default, where it has one worth saying."""

    def _get_help_string(self, action):
        text = action.help or ""
        d = action.default
        unset = d is None or d is False or d == [] or d is argparse.SUPPRESS  # 0 is a default worth saying
        shown = not unset and "%(default)" not in text
        return f"{text} (default: %(default)s)" if shown and action.option_strings else text


def add_scenario_options(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("scenario (default: the paper's Experiment II; a --scenario file's values first)")
    d = Scenario()

    def said(text: str, value) -> str:  # the option's own default is None: the scenario's applies
        return f"{text} (default: {value:g})" if isinstance(value, float) else f"{text} (default: {value})"

    g.add_argument("--scenario", metavar="FILE", help="TOML scenario file (options override it)")
    g.add_argument(
        "--algorithm", help=said("cpfa | gcfa | gcfa_plus | an installed plugin | package.module:Class", d.algorithm)
    )
    g.add_argument(
        "--server",
        help="the server strategy: cpfa | gcfa | gcfa_plus | an installed plugin | package.module:Class "
        "(default: the algorithm's own; gcfa for a plugin controller)",
    )
    g.add_argument("--preset", choices=PRESETS, help=said("parameter preset", d.preset))
    g.add_argument("--robots", type=int, help=said("robots in the swarm", d.robots))
    g.add_argument("--arena", type=float, metavar="M", help=said("arena side in metres", d.arena_m))
    g.add_argument("--resources", type=int, help=said("resources to collect", d.resources))
    g.add_argument("--distribution", choices=DISTRIBUTIONS, help=said("how the resources lie", d.distribution))
    g.add_argument("--seed", type=int, help=said("the trial's seed", d.seed))
    g.add_argument("--cell", type=float, metavar="M", help=said("visitation grid cell side", d.cell_m))
    g.add_argument("--time-limit", type=float, metavar="S", help=said("simulated seconds", d.time_limit_s))
    g.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override one parameter, e.g. search.arrival_m=0.05 (repeatable)",
    )


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    base = load_scenario(args.scenario) if args.scenario else Scenario()
    fields = {
        "algorithm": args.algorithm,
        "server": args.server,
        "preset": args.preset,
        "robots": args.robots,
        "arena_m": args.arena,
        "resources": args.resources,
        "distribution": args.distribution,
        "seed": args.seed,
        "cell_m": args.cell,
        "time_limit_s": args.time_limit,
    }
    changes = {k: v for k, v in fields.items() if v is not None}
    overrides = dict(base.overrides)
    overrides.update(parse_assignment(a) for a in args.set)
    scenario = strategies.typed(typed(base.replace(**changes, overrides=tuple(overrides.items()))))
    check(scenario)
    return scenario


def above(lo: float, kind: type = float, inclusive: bool = False, unit: str = "", most: float | None = None):
    """An argparse type: a finite number of ``kind`` above ``lo`` (or at least ``lo``),
    and at most ``most`` where a larger one would fail far from the argument."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a {'whole ' if kind is int else ''}number, got {text!r}"
            ) from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text}: must be a finite number")
        if not (value >= lo if inclusive else value > lo):
            raise argparse.ArgumentTypeError(f"{text}: must be {'at least' if inclusive else 'above'} {lo}{unit}")
        if most is not None and value > most:
            raise argparse.ArgumentTypeError(f"{text}: must be at most {most}{unit}")
        return value

    return parse


def new_file(text: str) -> str:
    """An argparse type: a file to write, not a directory, in a directory that exists."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a directory, not a file to write")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: its directory {path.parent} does not exist")
    return text


ZENOH_LINKS = ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream", "unixpipe", "serial", "vsock")


def endpoint(text: str) -> str:
    """An argparse type: a Zenoh endpoint, PROTOCOL/ADDRESS (tcp/HOST:PORT for an IP link)."""
    proto, slash, where = text.partition("/")
    if not slash or proto not in ZENOH_LINKS or not where:
        raise argparse.ArgumentTypeError(
            f"{text}: not a Zenoh endpoint (PROTOCOL/ADDRESS, e.g. tcp/127.0.0.1:7447; protocols: "
            f"{', '.join(ZENOH_LINKS)})"
        )
    if proto in ("tcp", "udp", "tls", "quic", "ws"):
        host, colon, port = where.partition("#")[0].rpartition(":")
        if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise argparse.ArgumentTypeError(f"{text}: expected {proto}/HOST:PORT, a port from 1 to 65535")
    return text
