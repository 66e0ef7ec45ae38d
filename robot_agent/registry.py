"""Finding controllers: an algorithm name -> the brain class that meets ``forage_api``.

Every process that builds a brain goes through ``make_brain`` here: the in-process
engine, each robot process, sweep and Dask workers. A name is one of the built-ins
(this project's own entry points in pyproject.toml), an installed plugin's entry
point (group ``swarm_forage.controllers``) or
``package.module:Class``, imported from the Python path or, failing that, from the
directory forage runs in (the launcher hands that directory to every process it
starts on ``PYTHONPATH``). ``check`` resolves a scenario's controller before any work:
a name that is unknown, a plugin that fails to import, a class that does not meet the
API or a ``plugin.*`` value it does not declare is one ``ControllerError`` line.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from forage_api import API_VERSION, Brain, Param, Setup
from forage_api.brain import world_of
from forage_api.params import resolve as resolve_params
from protocol.plugins import Found, Kind, PluginError
from protocol.scenario import PLUGIN, Scenario, plugin_overrides

CONTROLLERS = Kind("swarm_forage.controllers", "algorithm", "controller")  # built-ins: pyproject.toml
ControllerError = PluginError  # a controller that cannot be used; the message names it and what is wrong


@dataclass(frozen=True)
class Controller(Found):
    """A resolved controller: its class and where it came from."""

    @property
    def built_in(self) -> bool:
        return self.name in CONTROLLERS.built_in

    @property
    def declared(self) -> tuple[Param, ...]:
        return tuple(getattr(self.cls, "PARAMS", ()))

    def params(self, scenario: Scenario):
        """The plugin's parameters for ``scenario`` (checked), as a named tuple."""
        return resolve_params(self.declared, plugin_overrides(scenario.overrides), repr(self.name))

    def record_fields(self, scenario: Scenario) -> dict[str, Any]:
        """What a record carries of a plugin (nothing for a built-in)."""
        if self.built_in:
            return {}
        return {
            "controller_api": API_VERSION,
            "controller_dist": self.dist,
            "controller_version": self.version,
            "controller_source": self.source,
            "controller_params": self.params(scenario)._asdict(),
        }


def installed() -> list[str]:
    """The names ``--algorithm`` takes without a module path: built-ins and entry points."""
    return CONTROLLERS.installed()


_RESOLVED: dict[str, Controller] = {}


def resolve(name: str) -> Controller:
    """The controller a name stands for (imported once per process)."""
    if name not in _RESOLVED:
        _RESOLVED[name] = _checked(CONTROLLERS.find(name))
    return _RESOLVED[name]


def preload(name: str, ref: str) -> None:
    """A robot process: ``name`` is the class the launcher resolved it to, imported by
    its module path (``Controller.ref``), without a scan of the installed distributions
    (2 MiB and 25 ms a robot)."""
    if name not in CONTROLLERS.built_in and name not in _RESOLVED:
        c = CONTROLLERS.from_path(ref, provenance=False)
        _RESOLVED[name] = _checked(Found(name, c.cls, root=c.root))


def _checked(found: Found) -> Controller:
    name, cls = found.name, found.cls
    if not callable(getattr(cls, "step", None)):
        raise CONTROLLERS.unknown(name, f"{cls.__name__} has no step(observation) method")
    declared = getattr(cls, "PARAMS", ())
    if not isinstance(declared, tuple) or not all(isinstance(p, Param) for p in declared):
        raise CONTROLLERS.unknown(name, f"{cls.__name__}.PARAMS must be a tuple of forage_api.Param")
    return Controller(found.name, found.cls, found.dist, found.version, found.root)


def check(scenario: Scenario) -> Controller:
    """The scenario's controller, its parameters checked and one brain built and checked
    against the API: every error before any process starts or any trial runs."""
    c = resolve(scenario.algorithm)
    if c.built_in:  # a plugin that claims a built-in's name is said, not silently never run
        CONTROLLERS.refuse_rivals(c.name)
    params = c.params(scenario)
    if c.built_in and plugin_overrides(scenario.overrides):
        first = next(iter(plugin_overrides(scenario.overrides)))
        raise ControllerError(f"{PLUGIN}.{first}: {c.name} declares no plugin parameters")
    try:
        brain = c.cls(Setup(0, 0, scenario, np.random.default_rng(0), params, world_of(scenario)))
    except Exception as exc:
        raise CONTROLLERS.unknown(scenario.algorithm, f"building a brain failed: {type(exc).__name__}: {exc}") from None
    if not isinstance(brain, Brain):
        raise CONTROLLERS.unknown(scenario.algorithm, f"{c.cls.__name__} lacks the API's step")
    return c


def typed(scenario: Scenario) -> Scenario:
    """``scenario`` with its ``plugin.*`` values as their declared types (so that text from
    ``--set`` and numbers from a file give the same scenario and hash)."""
    given = plugin_overrides(scenario.overrides)
    if not given:
        return scenario
    values = check(scenario).params(scenario)._asdict()
    return scenario.with_overrides(**{f"{PLUGIN}.{k}": values[k] for k in given})


def make_brain(scenario: Scenario, robot_id: int, rng: np.random.Generator, boot_id: int = 0) -> Brain:
    c = resolve(scenario.algorithm)
    return c.cls(Setup(robot_id, boot_id, scenario, rng, c.params(scenario), world_of(scenario)))
