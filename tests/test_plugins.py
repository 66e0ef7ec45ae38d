"""Names claimed twice and plugin code that changed: each refused in one line, before any
work. Real distributions (dist-info directories on the Python path, as pip leaves them)
and the real ``forage`` command."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from protocol.scenario import ScenarioError

ROOT = Path(__file__).resolve().parent.parent
WALK = """
from forage_api import NEVER, Command

class Walk:
    def __init__(self, setup):
        self.robot_id, self.trip, self.queue_fill = setup.robot_id, 0, 0

    def step(self, obs):
        return Command(target=None, wake_tick=NEVER)
"""


def _distribution(where: Path, name: str, group: str, entry: str, module: str | None = None) -> None:
    """An installed distribution as pip leaves one: its metadata and entry points."""
    info = where / f"{name.replace('-', '_')}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{group}]\n{entry}\n")
    if module:
        (where / f"{module}.py").write_text(WALK)


def _forage(where: Path, *argv: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(where), str(ROOT)])}
    return subprocess.run(
        [sys.executable, "-m", "forage", "sim", "--time-limit", "5", *argv],
        cwd=where,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_two_distributions_claiming_one_controller_name_are_refused_naming_both(tmp_path):
    _distribution(tmp_path, "walker-a", "swarm_forage.controllers", "walker = walker_a:Walk", "walker_a")
    _distribution(tmp_path, "walker-b", "swarm_forage.controllers", "walker = walker_b:Walk", "walker_b")
    out = _forage(tmp_path, "--algorithm", "walker")
    assert out.returncode == 2 and out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert "algorithm 'walker': claimed by distribution walker-a (walker_a:Walk)" in lines[0]
    assert "and distribution walker-b (walker_b:Walk)" in lines[0]


def test_a_plugin_claiming_a_built_in_name_is_refused_naming_it(tmp_path):
    _distribution(tmp_path, "fake-gcfa", "swarm_forage.controllers", "gcfa = walker_a:Walk", "walker_a")
    out = _forage(tmp_path, "--algorithm", "gcfa")
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert "algorithm 'gcfa': the built-in's name, claimed too by distribution fake-gcfa" in out.stderr
    _distribution(tmp_path / "s", "fake-cpfa", "swarm_forage.servers", "cpfa = walker_a:Walk")
    out = _forage(tmp_path / "s", "--algorithm", "cpfa")
    assert out.returncode == 2 and "server 'cpfa': the built-in's name, claimed too by distribution fake-cpfa" in (
        out.stderr
    )


def test_a_second_distribution_claiming_an_installed_strategy_s_name_is_refused(tmp_path):
    pytest.importorskip("forage_sectors")  # the example server plugin (make setup installs it)
    _distribution(tmp_path, "other-sectors", "swarm_forage.servers", "sectors = walker_a:Walk", "walker_a")
    out = _forage(tmp_path, "--server", "sectors")
    assert out.returncode == 2, out.stderr
    assert "server 'sectors': claimed by distribution forage-sectors" in out.stderr
    assert "other-sectors (walker_a:Walk)" in out.stderr


STRATEGY = """
from forage_api import Decision

__version__ = "1.0"


class Plain:
    def __init__(self, setup):
        pass

    def decide(self, visit, board):
        return Decision()
"""


def test_a_sweep_refuses_to_resume_a_file_made_by_another_version_of_a_plugin(tmp_path, monkeypatch):
    from experiments.sweep import run_sweep
    from experiments.sweep_file import load_sweep
    from protocol.plugins import source_hash

    (tmp_path / "plain.py").write_text(STRATEGY)
    (tmp_path / "s.toml").write_text(
        "seeds = 1\n[base]\nrobots = 2\narena_m = 4.0\nresources = 2\ntime_limit_s = 30.0\n"
        '[axes]\nserver = ["plain:Plain"]\n'
    )
    monkeypatch.chdir(tmp_path)
    sweep = load_sweep(tmp_path / "s.toml")
    first = run_sweep(sweep, tmp_path / "out.parquet", workers=1)
    assert list(first["server_version"]) == ["1.0"] and first["server_source"].notna().all()
    assert len(run_sweep(sweep, tmp_path / "out.parquet", workers=1)) == 1  # the same code: resumed
    (tmp_path / "plain.py").write_text(STRATEGY + "\n# a change\n")
    source_hash.cache_clear()
    with pytest.raises(ScenarioError, match=r"out\.parquet: holds runs of server 'plain:Plain' 1\.0 \(source "):
        run_sweep(sweep, tmp_path / "out.parquet", workers=1)


def test_the_built_ins_are_this_project_s_own_entry_points():
    """Declared once, in pyproject.toml: what pip installed lists them under this
    distribution, and each name resolves to the class its entry point names."""
    from importlib import metadata

    from central_server.strategies import SERVERS
    from central_server.strategies import resolve as strategy
    from robot_agent.registry import CONTROLLERS
    from robot_agent.registry import resolve as controller

    for kind, resolve in ((CONTROLLERS, controller), (SERVERS, strategy)):
        eps = metadata.entry_points(group=kind.group)
        installed = {ep.name: ep.value for ep in eps if ep.dist.name == "swarm-forage"}
        assert installed == kind.built_in and set(installed) == {"cpfa", "gcfa", "gcfa_plus"}
        for name, ref in installed.items():
            found = resolve(name)
            assert found.built_in and found.ref == ref


HOOK = """
__version__ = "2.0"


class Counts:
    def __init__(self, setup):
        pass

    def tick(self, state):
        state.measure("out", len(state.slots))
"""


def test_a_sweep_refuses_to_resume_a_file_made_by_another_version_of_a_world_hook(tmp_path, monkeypatch):
    from experiments.sweep import run_sweep
    from experiments.sweep_file import load_sweep
    from protocol.plugins import source_hash

    (tmp_path / "counts.py").write_text(HOOK)
    (tmp_path / "s.toml").write_text(
        "seeds = 1\n[base]\nrobots = 2\narena_m = 4.0\nresources = 2\ntime_limit_s = 30.0\n"
        '[base.params.world]\nhook = "counts:Counts"\n[axes]\nalgorithm = ["cpfa"]\n'
    )
    monkeypatch.chdir(tmp_path)
    sweep = load_sweep(tmp_path / "s.toml")
    first = run_sweep(sweep, tmp_path / "out.parquet", workers=1)
    assert list(first["hook_version"]) == ["2.0"] and first["hook_source"].notna().all()
    assert len(run_sweep(sweep, tmp_path / "out.parquet", workers=1)) == 1  # the same code: resumed
    (tmp_path / "counts.py").write_text(HOOK + "\n# a change\n")
    source_hash.cache_clear()
    with pytest.raises(ScenarioError, match=r"out\.parquet: holds runs of hook 'counts:Counts' 2\.0 \(source "):
        run_sweep(sweep, tmp_path / "out.parquet", workers=1)
