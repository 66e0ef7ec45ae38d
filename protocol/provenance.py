"""Which versions produced a record (without importing zenoh)."""

from __future__ import annotations

import functools
import hashlib
import subprocess
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# what says which code produced a record, not what it did: equal records may differ here
PROVENANCE_FIELDS = (
    "version",
    "git_commit",
    "git_dirty",
    "git_diff",
    "zenoh_version",
    "pymunk_version",
    "numpy_version",
    "numba_version",
    "controller_api",
    "controller_dist",
    "controller_version",
    "controller_source",
    "server_strategy",
    "server_api",
    "server_dist",
    "server_version",
    "server_source",
)


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


GIT_TIMEOUT_S = 60  # a starved git (a loaded machine, a nice'd batch) takes seconds, not minutes


@functools.cache
def provenance() -> dict[str, str | None]:
    try:
        commit = (
            subprocess.run(
                ["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, timeout=GIT_TIMEOUT_S
            ).stdout.strip()
            or None
        )
        # uncommitted changes to tracked files: the commit alone does not say what ran, the
        # diff's hash tells two dirty trees at one commit apart
        diff = (
            subprocess.run(
                ["git", "diff", "HEAD", "--binary"], cwd=ROOT, capture_output=True, timeout=GIT_TIMEOUT_S
            ).stdout
            if commit
            else None
        )
        dirty = bool(diff) if commit else None
        diff_hash = hashlib.sha256(diff).hexdigest()[:16] if diff else None
    except (OSError, subprocess.SubprocessError):
        commit = dirty = diff_hash = None
    return {
        "version": _version("swarm-forage"),
        "git_commit": commit,
        "git_dirty": dirty,
        "git_diff": diff_hash,
        "zenoh_version": _version("eclipse-zenoh"),
        "pymunk_version": _version("pymunk"),
        "numpy_version": _version("numpy"),
        "numba_version": _version("numba"),  # the world's compiled loops (world/kernels.py)
    }
