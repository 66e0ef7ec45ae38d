"""Finding a plugin class by name: a built-in, an installed entry point, or ``module:Class``.

Controllers (robot_agent.registry, group ``swarm_forage.controllers``) and server
strategies (central_server.strategies, group ``swarm_forage.servers``) are found the
same way. A ``module:Class`` is imported from the Python path or, failing that, from
the directory forage runs in (the launcher hands that directory to every process it
starts on ``PYTHONPATH``). What a name is not, or what fails to import, is one
``PluginError`` line that says what is installed.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import os
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

from protocol.scenario import ScenarioError

OWN = "swarm-forage"  # this project's distribution: its own entry points are the built-ins
PYPROJECT = Path(__file__).resolve().parent.parent / "pyproject.toml"


@functools.cache
def own_entry_points(group: str) -> dict[str, str]:
    """This project's own plugins of ``group``, name -> ``module:Class``, as its
    pyproject.toml declares them: read from that file in a source tree (no scan of the
    installed distributions, which costs a robot process 2 MiB), from the installed
    metadata otherwise."""
    if PYPROJECT.exists():
        project = tomllib.loads(PYPROJECT.read_text(encoding="utf-8")).get("project", {})
        if project.get("name") == OWN:
            return dict(project.get("entry-points", {}).get(group, {}))
    from importlib import metadata

    try:
        dist = metadata.distribution(OWN)
    except metadata.PackageNotFoundError:
        return {}
    return {ep.name: ep.value for ep in dist.entry_points if ep.group == group}


class PluginError(ScenarioError):
    """A plugin that cannot be used; the message names it and what is wrong."""


@dataclass(frozen=True)
class Found:
    """A class a name resolved to, and where it came from."""

    name: str
    cls: type
    dist: str | None = None  # the distribution that installed it (None: built-in or not installed)
    version: str | None = None
    root: str | None = None  # a module:Class found in the working directory: that directory

    @property
    def ref(self) -> str:
        """Its class as ``module:Class``, which finds it again without a name lookup."""
        return f"{self.cls.__module__}:{self.cls.__qualname__}"

    @property
    def source(self) -> str | None:
        """A hash of its code: every ``.py`` file of its top-level package (or its module
        alone), so that a record says which code ran even when the version number stayed."""
        return source_hash(self.cls.__module__.partition(".")[0])


class Kind:
    """One kind of plugin: its entry-point group (this project's own entry points in it
    are the built-ins) and what a name of it is called."""

    def __init__(self, group: str, what: str, noun: str):
        self.group, self.what, self.noun = group, what, noun

    @property
    def built_in(self) -> dict[str, str]:
        """The built-ins' names and their ``module:Class``."""
        return own_entry_points(self.group)

    def load_built_in(self, name: str) -> type:
        module, _, attr = self.built_in[name].partition(":")
        return getattr(importlib.import_module(module), attr)

    def entry_points(self):
        return _entry_points(self.group)

    def installed(self) -> list[str]:
        """The names taken without a module path: built-ins and entry points."""
        return sorted({*self.built_in, *(ep.name for ep in self.entry_points())})

    def unknown(self, name: str, what: str) -> PluginError:
        names = ", ".join(self.installed())
        known = f"installed: {names}" if names else "none installed"
        return PluginError(f"{self.what} {name!r}: {what} ({known}; or package.module:Class)")

    def refuse_rivals(self, name: str) -> None:
        """One line if ``name`` is claimed twice: by a built-in and an installed
        distribution's entry point, or by two distributions."""
        claims = sorted(
            {(ep.dist.name if ep.dist else "?", ep.value) for ep in self.entry_points() if ep.name == name}
            - self._own()
        )
        said = " and ".join(f"distribution {d} ({v})" for d, v in claims)
        if name in self.built_in and claims:
            raise PluginError(
                f"{self.what} {name!r}: the built-in's name, claimed too by {said} in group {self.group}; "
                "rename that entry point"
            )
        if len({d for d, _ in claims}) > 1:
            raise PluginError(
                f"{self.what} {name!r}: claimed by {said} in group {self.group}; "
                "uninstall one, or rename its entry point"
            )

    def _own(self) -> set[tuple[str, str]]:
        """This project's own claims, as the installed entry points list them."""
        return {(OWN, ref) for ref in self.built_in.values()}

    def find(self, name: str) -> Found:
        """The class ``name`` stands for; a PluginError if none, or if two claim it."""
        if name in self.built_in:
            return Found(name, self.load_built_in(name))
        if ":" in name:
            return self.from_path(name)
        eps = [ep for ep in self.entry_points() if ep.name == name and (ep.dist and ep.dist.name) != OWN]
        if not eps:
            raise self.unknown(name, f"no such {self.noun}")
        self.refuse_rivals(name)
        ep = eps[0]
        try:
            cls = ep.load()
        except Exception as exc:  # a plugin's import may fail in any way: say how, in one line
            raise self.unknown(name, f"plugin {ep.value} failed to import: {type(exc).__name__}: {exc}") from None
        dist = ep.dist.name if ep.dist else None
        return Found(name, self.a_class(name, cls), dist, ep.dist.version if ep.dist else None)

    def from_path(self, name: str, provenance: bool = True) -> Found:
        module, _, attr = name.partition(":")
        root = None
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module.partition(".")[0] or os.getcwd() in sys.path:
                raise self.unknown(name, f"import failed: {exc}, not on the Python path nor in {os.getcwd()}") from None
            root = os.getcwd()  # as `python -m` would: the directory forage runs in
            sys.path.append(root)
            try:
                mod = importlib.import_module(module)
            except Exception as exc:
                sys.path.remove(root)
                raise self.unknown(name, f"import failed: {type(exc).__name__}: {exc}") from None
        except Exception as exc:
            raise self.unknown(name, f"import failed: {type(exc).__name__}: {exc}") from None
        cls = getattr(mod, attr, None)
        if cls is None:
            raise self.unknown(name, f"module {module} has no {attr!r}")
        dist, version = distribution(module) if provenance else (None, None)
        if dist is None:  # not installed: the module's own version, if it says one
            version = str(getattr(mod, "__version__", "")) or None
        return Found(name, self.a_class(name, cls), dist, version, root)

    def a_class(self, name: str, cls) -> type:
        """``cls`` if it is a class (each kind checks the rest)."""
        if not isinstance(cls, type):
            raise self.unknown(name, f"{cls!r} is not a class")
        return cls


def distribution(module: str) -> tuple[str | None, str | None]:
    """The installed distribution a module's top-level package comes from, if any."""
    from importlib import metadata

    dists = metadata.packages_distributions().get(module.partition(".")[0], [])
    if not dists:
        return None, None
    return dists[0], metadata.version(dists[0])


@functools.cache
def _entry_points(group: str):
    """The installed entry points of ``group``, read once a process (each trial's checks
    ask again; what is installed does not change under a running process)."""
    # imported here: importlib.metadata costs a robot process 2 MiB, and a built-in needs none of it
    from importlib import metadata

    return metadata.entry_points(group=group)


@functools.cache
def source_hash(package: str) -> str | None:
    """The first 16 hex digits of a SHA-256 over each ``.py`` file of an imported
    top-level package or module (its path within the package, then its bytes)."""
    mod = sys.modules.get(package)
    where = getattr(mod, "__file__", None)
    if where is None:
        return None
    top = Path(where)
    files = sorted(top.parent.rglob("*.py")) if top.name == "__init__.py" else [top]
    h = hashlib.sha256()
    for f in files:
        h.update(str(f.relative_to(top.parent)).encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()[:16]
