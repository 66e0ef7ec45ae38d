"""The layer contracts (import-linter, in pyproject.toml) hold, and they do bite: a copy
of the tree with one upward import fails them."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("protocol", "world", "robot_agent", "central_server", "experiments", "deploy", "dashboard", "forage")
LINT = Path(sys.executable).with_name("lint-imports")


def _lint(tree: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(tree))
    return subprocess.run(
        [str(LINT), "--config", str(tree / "pyproject.toml")],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def _copy(tmp_path: Path) -> Path:
    tree = tmp_path / "tree"
    for name in PACKAGES:
        shutil.copytree(ROOT / name, tree / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tree / "pyproject.toml")
    return tree


@pytest.mark.distributed  # starts a process
def test_the_tree_keeps_its_layers(tmp_path):
    out = _lint(_copy(tmp_path))
    assert out.returncode == 0, out.stdout[-2000:]
    assert "0 broken" in out.stdout


@pytest.mark.distributed  # starts a process
def test_an_upward_import_breaks_the_build(tmp_path):
    tree = _copy(tmp_path)
    with open(tree / "world" / "core.py", "a") as f:  # a core reaching up to a harness
        f.write("\n\ndef _up():\n    from experiments import engine  # noqa: F401\n")
    with open(tree / "robot_agent" / "cpfa.py", "a") as f:  # a pure brain touching Zenoh
        f.write("\n\ndef _wire():\n    import zenoh  # noqa: F401\n")
    out = _lint(tree)
    assert out.returncode != 0
    assert "world.core -> experiments.engine" in out.stdout
    assert "robot_agent.cpfa -> zenoh" in out.stdout


BLOCK_ZENOH = """
import sys
sys.modules["zenoh"] = None  # any import of zenoh now raises ImportError
try:
    import zenoh
    sys.exit(3)
except ImportError:
    pass
import pytest
sys.exit(pytest.main(["-o", "addopts=", "-q", "-p", "no:cacheprovider", "tests/machines"]))
"""


@pytest.mark.distributed  # starts a process
def test_the_node_state_machines_run_their_tests_without_zenoh():
    out = subprocess.run([sys.executable, "-c", BLOCK_ZENOH], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]
    assert " passed" in out.stdout and "failed" not in out.stdout and "error" not in out.stdout
