"""Server strategies: the built-ins, and finding one by name.

A name is a built-in (``cpfa``, ``gcfa``, ``gcfa_plus``: this project's own entry
points in pyproject.toml, found as a plugin's are), an installed plugin's entry point
(group ``swarm_forage.servers``) or ``package.module:Class``, found as
controllers are (protocol.plugins). A scenario names its strategy in ``server``; left
empty, a built-in controller's own, and GCFA's for a plugin controller.

The built-ins decide, for each accepted request, in this order (docs/model.md):
CPFA's lays the pheromone a robot asks for where it found resources, then draws a
waypoint if one is asked for; GCFA's does the same and, when a block is asked for
and no waypoint was given, picks the least-visited block and reserves its centre
cell (GCFA+'s: all of its cells, and among tied blocks the nearest to the nest).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from central_server.grid import block_of
from forage_api import API_VERSION, Param
from forage_api.params import resolve as resolve_params
from forage_api.server import Decision, ServerSetup, Visit
from protocol.plugins import Found, Kind, PluginError
from protocol.scenario import STRATEGY, Scenario, plugin_overrides


class CpfaServer:
    """CPFA's server: pheromone waypoints, laid at finds and drawn by weight."""

    def __init__(self, setup: ServerSetup):
        self.rng = setup.rng

    def decide(self, visit: Visit, board) -> Decision:
        if visit.lay_at is not None:
            board.lay(visit.lay_at[0], visit.lay_at[1], visit.now_s)
        return Decision(waypoint=board.choose_waypoint(visit.now_s, self.rng) if visit.want_waypoint else None)


class GcfaServer(CpfaServer):
    """GCFA's server: CPFA's, and the least-visited block for a robot without a waypoint."""

    def __init__(self, setup: ServerSetup):
        super().__init__(setup)
        g = setup.scenario.params.gcfa
        self.side, self.reserve_centre = g.block_cells, g.reserve_block
        self.reserve_all = self.near_first = False

    def decide(self, visit: Visit, board) -> Decision:
        decision = super().decide(visit, board)
        if not visit.want_block or decision.waypoint is not None:
            return decision
        block = board.least_visited_block(self.side, self.rng, self.near_first)
        if self.reserve_all:
            board.reserve(block_of(block, self.side, board.n))
        elif self.reserve_centre:
            board.reserve((block,))
        return decision._replace(block=block)


class GcfaPlusServer(GcfaServer):
    """GCFA+'s server side: ``plus.reserve_all`` and ``plus.near_first``."""

    def __init__(self, setup: ServerSetup):
        super().__init__(setup)
        plus = setup.scenario.params.plus
        self.reserve_all, self.near_first = plus.reserve_all, plus.near_first


SERVERS = Kind("swarm_forage.servers", "server", "server strategy")  # built-ins: pyproject.toml
DEFAULT = "gcfa"  # a plugin controller's, unless it names its own (SERVER)


@dataclass(frozen=True)
class Strategy(Found):
    """A resolved server strategy: its class and where it came from."""

    @property
    def built_in(self) -> bool:
        return self.name in SERVERS.built_in

    @property
    def declared(self) -> tuple[Param, ...]:
        return tuple(getattr(self.cls, "PARAMS", ()))

    def params(self, scenario: Scenario):
        """The strategy's parameters for ``scenario`` (checked), as a named tuple."""
        return resolve_params(self.declared, plugin_overrides(scenario.overrides, STRATEGY), repr(self.name), STRATEGY)

    def record_fields(self, scenario: Scenario) -> dict[str, Any]:
        """What a record carries of its strategy: its name; and of a plugin, where it came from."""
        if self.built_in:
            return {"server_strategy": self.name}
        return {
            "server_strategy": self.name,
            "server_api": API_VERSION,
            "server_dist": self.dist,
            "server_version": self.version,
            "server_source": self.source,
            "server_params": self.params(scenario)._asdict(),
        }


_RESOLVED: dict[str, Strategy] = {}


def resolve(name: str) -> Strategy:
    """The strategy a name stands for (imported once per process)."""
    if name not in _RESOLVED:
        found = SERVERS.find(name)
        if not callable(getattr(found.cls, "decide", None)):
            raise SERVERS.unknown(name, f"{found.cls.__name__} has no decide(visit, board) method")
        declared = getattr(found.cls, "PARAMS", ())
        if not isinstance(declared, tuple) or not all(isinstance(p, Param) for p in declared):
            raise SERVERS.unknown(name, f"{found.cls.__name__}.PARAMS must be a tuple of forage_api.Param")
        _RESOLVED[name] = Strategy(found.name, found.cls, found.dist, found.version, found.root)
    return _RESOLVED[name]


def name_of(scenario: Scenario) -> str:
    """The strategy a scenario runs: its ``server``, else a built-in controller's own,
    else GCFA's (which serves every request the controller API has)."""
    if scenario.server:
        return scenario.server
    return scenario.algorithm if scenario.algorithm in SERVERS.built_in else DEFAULT


def check(scenario: Scenario) -> Strategy:
    """The scenario's strategy, its parameters checked: every error before any work."""
    s = resolve(name_of(scenario))
    if s.built_in:  # a plugin that claims a built-in's name is said, not silently never run
        SERVERS.refuse_rivals(s.name)
    given = plugin_overrides(scenario.overrides, STRATEGY)
    if s.built_in and given:
        raise PluginError(f"{STRATEGY}.{next(iter(given))}: the {s.name} server declares no strategy parameters")
    s.params(scenario)
    return s


def make_strategy(scenario: Scenario, rng):
    """The scenario's strategy, built to draw from the server's stream ``rng``."""
    s = check(scenario)
    return s.cls(ServerSetup(scenario, rng, s.params(scenario)))


def typed(scenario: Scenario) -> Scenario:
    """``scenario`` with its ``strategy.*`` values as their declared types (so that text
    from ``--set`` and numbers from a file give the same scenario and hash)."""
    given = plugin_overrides(scenario.overrides, STRATEGY)
    if not given:
        return scenario
    values = check(scenario).params(scenario)._asdict()
    return scenario.with_overrides(**{f"{STRATEGY}.{k}": values[k] for k in given})
