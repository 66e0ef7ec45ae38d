"""The scenario options every ``forage`` command takes, and the scenario they give."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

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
        shown = action.default not in (None, False, [], argparse.SUPPRESS) and "%(default)" not in text
        return f"{text} (default: %(default)s)" if shown and action.option_strings else text


def add_scenario_options(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("scenario (default: the paper's Experiment II)")
    g.add_argument("--scenario", metavar="FILE", help="TOML scenario file (options override it)")
    g.add_argument("--algorithm", help="cpfa | gcfa | gcfa_plus | an installed plugin | package.module:Class")
    g.add_argument("--preset", choices=PRESETS, help="parameter preset")
    g.add_argument("--robots", type=int)
    g.add_argument("--arena", type=float, metavar="M", help="arena side in metres")
    g.add_argument("--resources", type=int)
    g.add_argument("--distribution", choices=DISTRIBUTIONS)
    g.add_argument("--seed", type=int)
    g.add_argument("--cell", type=float, metavar="M", help="visitation grid cell side")
    g.add_argument("--time-limit", type=float, metavar="S", help="simulated seconds")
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
    scenario = typed(base.replace(**changes, overrides=tuple(overrides.items())))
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
