"""A controller plugin's own parameters: declared by the plugin, checked like the built-ins'."""

from __future__ import annotations

import functools
from collections import namedtuple
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from protocol.scenario import PLUGIN, ScenarioError, check_value


@dataclass(frozen=True)
class Param:
    """One parameter a plugin declares: set as ``plugin.<name>`` for a controller and
    ``strategy.<name>`` for a server strategy (``--set``, scenario and sweep files), listed
    by ``forage params --algorithm NAME``."""

    name: str  # a Python identifier: the parameter is plugin.<name>
    default: bool | int | float | str  # its type is the parameter's type
    help: str  # one line for forage params
    lo: float | None = None  # numbers: the closed range [lo, hi]
    hi: float | None = None  # (both or neither)
    choices: tuple = ()  # text or numbers: the values allowed

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ValueError(f"Param {self.name!r}: the name must be a Python identifier")
        if not isinstance(self.default, (bool, int, float, str)):
            raise ValueError(f"Param {self.name}: the default must be a bool, int, float or str")
        if (self.lo is None) != (self.hi is None):
            raise ValueError(f"Param {self.name}: give both lo and hi, or neither")
        check_value(f"{PLUGIN}.{self.name}", self.default, self.default, self.lo, self.hi, self.choices)

    def check(self, value: Any, group: str = PLUGIN) -> Any:
        """``value`` (or its text) as this parameter's type, within its bounds."""
        return check_value(f"{group}.{self.name}", value, self.default, self.lo, self.hi, self.choices)


def resolve(declared: tuple[Param, ...], values: Mapping[str, Any], who: str, group: str = PLUGIN):
    """The named tuple of every declared parameter: ``values`` checked over the defaults.
    An undeclared name is a ScenarioError naming ``who`` and what it declares. ``group``:
    ``plugin`` for a controller's, ``strategy`` for a server strategy's."""
    names = [p.name for p in declared]
    unknown = sorted(set(values) - set(names))
    if unknown:
        known = ", ".join(f"{group}.{n}" for n in names) or "none"
        raise ScenarioError(f"{group}.{unknown[0]}: {who} declares no such parameter (it declares: {known})")
    return _tuple_of(tuple(names))(*(p.check(values.get(p.name, p.default), group) for p in declared))


@functools.cache
def _tuple_of(names: tuple[str, ...]) -> type:
    return namedtuple("Params", names)
