"""The scenario options every ``forage`` command takes, and the scenario they give."""

from __future__ import annotations

import argparse

from protocol.scenario import DISTRIBUTIONS, PRESETS, Scenario, load_scenario, parse_assignment
from robot_agent.registry import check, typed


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
