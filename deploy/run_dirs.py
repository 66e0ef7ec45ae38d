"""Run directories: where a run without --run-dir keeps its logs, store and record."""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

# a run without --run-dir keeps its logs, store and record for inspection under RUNS_DIR;
# the newest RUNS_KEPT stay, older ones go when a run starts (tests and benchmarks made
# hundreds), but never one touched within RUNS_IDLE_S: a live run rewrites its progress file.
# One per user: a shared temp dir would let one user's runs block (or prune) another's
RUNS_DIR = Path(tempfile.gettempdir()) / (f"forage-runs-{os.getuid()}" if hasattr(os, "getuid") else "forage-runs")
RUNS_KEPT = 20
RUNS_IDLE_S = 3600.0


def new_run_dir(base: Path = RUNS_DIR, kept: int = RUNS_KEPT, idle_s: float = RUNS_IDLE_S) -> Path:
    """A fresh run directory under ``base``, after removing the old ones beyond the newest
    ``kept`` (this one included) that have been idle for ``idle_s``."""
    base.mkdir(mode=0o700, parents=True, exist_ok=True)
    runs = []
    for path in base.glob("run-*"):
        try:
            runs.append((path.stat().st_mtime, path))
        except OSError:  # another launcher removed it just now
            pass
    runs.sort(reverse=True)
    now = time.time()
    for mtime, path in runs[max(kept - 1, 0) :]:
        if now - mtime > idle_s and path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
    return Path(tempfile.mkdtemp(prefix="run-", dir=base))
