"""Run a deployment: start it, supervise it with its fault schedule until the world
finishes, stop everything, and return the run record."""

from __future__ import annotations

import json
import os
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import psutil

from deploy.faults import Faults
from deploy.launcher import Launcher
from protocol.security import write_private


def run_deployment(
    launcher: Launcher,
    on_tick: Callable[[Launcher], None] | None = None,
    poll_s: float = 0.1,
    callback_errors: str = "record",
) -> dict[str, Any]:
    """Start, supervise until the world finishes, stop everything, return the record.

    An exception raised by ``on_tick`` (a monitor, a dashboard) never decides a run: by
    default it is recorded in ``monitor_failures`` and the run goes on without the
    callback. Tests pass ``callback_errors="raise"``: the run is stopped and the
    exception raised, so a broken test callback fails its test where it broke.
    """
    if callback_errors not in ("record", "raise"):
        raise ValueError(f"callback_errors must be 'record' or 'raise', not {callback_errors!r}")

    def terminate(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, terminate)
    # also when started with SIGINT ignored (a shell's background job): Ctrl-C or kill -INT
    # must still stop the run cleanly
    old_int = signal.signal(signal.SIGINT, terminate)
    faults = Faults(launcher)
    interrupted = False
    try:
        launcher.start()
        rc = _supervise(launcher, faults, on_tick, poll_s, callback_errors)
        launcher.sampler.sample(launcher.children(), full=True)  # the run is over: every robot's memory, once more
        if rc != 0:
            raise RuntimeError(f"the world exited with code {rc}: {failure_cause(launcher.dir)}")
    except KeyboardInterrupt:
        interrupted = True  # the world writes the record of so far as it stops (world.node)
    finally:
        faults.stop()
        launcher.stop()
        signal.signal(signal.SIGTERM, old)
        signal.signal(signal.SIGINT, old_int)
    if interrupted and (launcher.world is None or not (launcher.dir / "world.json").exists()):
        raise KeyboardInterrupt  # before the clock: nothing to record
    record = _record(launcher, faults)
    if interrupted:
        raise RunInterrupted(record)
    return record


def _supervise(launcher: Launcher, faults: Faults, on_tick, poll_s: float, callback_errors: str) -> int:
    """Until the world exits: the fault plan's actions, the launcher's poll, the callback."""
    while True:
        faults.step()
        rc = launcher.poll()
        if on_tick is not None:
            try:
                on_tick(launcher)
            except Exception as exc:
                if callback_errors == "raise":
                    raise
                launcher.monitor_failed(f"{type(exc).__name__}: {exc}"[:300])
                on_tick = None
        if rc is not None:
            return rc
        time.sleep(poll_s)


def _record(launcher: Launcher, faults: Faults) -> dict[str, Any]:
    """The run's record, written to record.json (a host of several: its agent writes it)."""
    record = launcher.record() if launcher.world is not None else launcher.host_record()
    record["processes"]["orphans"] = len(orphans(launcher.procs.groups, launcher.started_at))
    record["faults"] = {"log": [what for _, what in faults.log], "skipped": faults.skipped}
    if launcher.plan is None:
        tmp = launcher.dir / "record.json.tmp"  # whole or not at all, and its user's alone
        write_private(tmp, json.dumps(record))
        tmp.replace(launcher.dir / "record.json")
    return record


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) once the clock ran: ``record`` is the run's so far, marked
    ``interrupted``, and in the run directory's record.json."""

    def __init__(self, record: dict[str, Any]):
        super().__init__("interrupted")
        self.record = record


def failure_cause(run_dir: Path) -> str:
    """One line on why a run failed: a robot over its memory cap, else the world log's
    last line (its exception), with where the logs are."""
    for log in sorted(run_dir.glob("robot-*.log")):
        for line in _lines(log):
            if "memory cap" in line:
                return f"{line} (logs in {run_dir})"
    last = next((line for line in reversed(_lines(run_dir / "world.log")) if line.strip()), "")
    return f"{last[:200]} (logs in {run_dir})" if last else f"see {run_dir}/world.log"


def _lines(path: Path) -> list[str]:
    try:
        return path.read_text(errors="replace").splitlines()
    except OSError:
        return []


def orphans(groups: set[int], since: float) -> list[int]:
    """Processes still alive in the process groups of this launcher's children (each child
    leads one: ``start_new_session``), other than this one and its parents; there should
    never be any after stop(). Only processes started since the launcher was are counted,
    so that a reused process-group id of someone else's is not."""
    found = []
    me = {os.getpid(), *(p.pid for p in psutil.Process().parents())}
    for p in psutil.process_iter(["create_time", "status"]):
        try:
            if p.pid in me or p.info["status"] == psutil.STATUS_ZOMBIE:  # a zombie is gone, but for its reaper
                continue
            if os.getpgid(p.pid) in groups and p.info["create_time"] >= since - 1.0:
                found.append(p.pid)
        except (psutil.Error, ProcessLookupError, PermissionError):
            pass
    return found
