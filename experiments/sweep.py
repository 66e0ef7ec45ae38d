"""Sweeps run: each trial of a sweep file (experiments.sweep_file) in a worker, its row
written to one Parquet file as results come in, atomically; a rerun skips every trial
whose key (scenario hash + seed) and coordinates are already there, and refuses a file
of another base or another code's rows."""

from __future__ import annotations

import itertools
import json
import math
import os
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import pandas as pd

from central_server import strategies
from experiments.bases import NOT_BASE, SCENARIO_COLUMNS, difference, dropped, row_base
from experiments.sweep_file import Sweep, Trial
from protocol.judge import BrainFault
from protocol.provenance import provenance
from protocol.scenario import (
    SCENARIO_FIELDS,
    Scenario,
    ScenarioError,
)
from robot_agent import registry
from world import hooks
from world.hooks import HookFault

FLUSH_S = 5.0


def run_guarded(scenario: Scenario, harness: str = "inprocess") -> dict[str, Any]:
    """One trial's record or, if it failed, a record of the failure: the sweep keeps the
    rows that finished, and a rerun retries this one."""
    try:
        record = run_one(scenario, harness)
    except Exception as exc:  # any failure of one trial is that trial's row, not the sweep's end
        return failed(scenario, exc)
    if record.get("world_fault"):  # the world's hook failed: the run ended there
        f = record["world_fault"]
        return failed(scenario, HookFault(f["hook"], f["tick"], f["cause"]))
    faults = record.get("brain_faults")
    if faults and scenario.params.faults.brain_fault == "stop":  # the run ended there: a failed trial
        f = faults[0]
        return failed(scenario, BrainFault(f["robot"], f["boot"], f["tick"], f["kind"], f["cause"]))
    if faults:  # a fault experiment's trial: kept, its faults as text in one column
        record["brain_faults"] = json.dumps(faults)
    return record


def failed(scenario: Scenario, exc: BaseException) -> dict[str, Any]:
    return {
        **{k: getattr(scenario, k) for k in SCENARIO_FIELDS if k not in ("obstacles", "boundary")},
        **({"obstacles": [o.to_dict() for o in scenario.obstacles]} if scenario.obstacles else {}),
        **({"boundary": scenario.boundary.to_dict()} if scenario.boundary is not None else {}),
        "overrides": dict(scenario.overrides),
        "scenario_hash": scenario.hash(),
        "collected": 0,
        "censored": True,
        # a brain's fault says itself (robot, tick, kind, cause); anything else, its type too
        "error": (str(exc) if isinstance(exc, (BrainFault, HookFault)) else f"{type(exc).__name__}: {exc}")[:500],
    }


def run_one(scenario: Scenario, harness: str = "inprocess") -> dict[str, Any]:
    """One trial's row (runs in a worker process)."""
    if harness == "distributed":
        from deploy.launcher import Launcher
        from deploy.run import run_deployment

        record = run_deployment(Launcher(scenario))  # it runs the scenario's fault schedule
        grid = None
    else:
        from experiments.engine import Trial as EngineTrial

        t0 = time.perf_counter()
        trial = EngineTrial(scenario)
        while not trial.finished:
            trial.tick()
        record = trial.record(time.perf_counter() - t0)
        grid = trial.server.grid.visits.ravel().tolist()
    record["final_visits"] = grid
    return record


# a record's fields kept as JSON text in a row: a map, or rows of mixed types ([tick, what,
# robot]), is no Parquet column
JSON_FIELDS = ("overrides", "obstacles", "boundary", "deliveries", "counters", "lives", "audit", "controller_params")
JSON_FIELDS += ("server_params", "hook_params", "hook_measures", "world_fault", "series", "time_use")


def flat_row(trial: Trial, record: dict[str, Any], sweep: str) -> dict[str, Any]:
    row = {
        k: v for k, v in record.items() if k not in ("overrides", "counters", "server", "processes", "robot_counters")
    }
    for field in JSON_FIELDS:
        if field in record:
            row[field] = json.dumps(record[field], sort_keys=True)
    for field in ("completion_time_s", "last_pickup_s"):  # a float column whatever finishes first
        if row.get(field) is None:
            row[field] = math.nan
    row["sweep"] = sweep
    row["seed_index"] = trial.index
    row["trial_key"] = trial.key
    for name, value in trial.coords:
        row[f"axis.{name}"] = value
    if "variant" in dict(trial.coords):
        row["variant_rank"] = trial.rank
    return row


def refuse_other_base(sweep: Sweep, frame: pd.DataFrame, out: Path) -> None:
    """A results file holds one base: rows of a sweep on another (an edited ``[base]``,
    another sweep) would be pooled with them by whatever reads the file."""
    if not len(frame):
        return
    overrides = [json.loads(o) if isinstance(o, str) else {} for o in frame.get("overrides", [])]
    axes = {name for name, _ in sweep.axes}
    variant_keys = {k for _, coords in sweep.variants for k, _ in coords}
    drop = dropped(frame, overrides) | NOT_BASE | axes | variant_keys
    fields = {k: getattr(sweep.base, k) for k in SCENARIO_COLUMNS}
    ours = row_base(fields, dict(sweep.base.overrides), drop)
    for row, o in zip(frame.to_dict("records"), overrides):
        theirs = row_base(row, o, drop)
        if theirs != ours:
            raise ScenarioError(
                f"{out}: holds runs of another scenario ({difference(ours, theirs)}); "
                "write this sweep elsewhere with --out"
            )


def refuse_other_code(frame: pd.DataFrame, out: Path) -> None:
    """A results file holds one tree's runs: a sweep resumed from another commit (or with
    other library versions) would leave a file whose rows no single tree reproduces."""
    if not len(frame):
        return
    for field, value in provenance().items():
        if field not in frame:
            continue
        theirs = sorted({None if pd.isna(v) else v for v in frame[field]}, key=str)
        if theirs != [value]:
            if field == "git_commit":
                how = "a checkout of that tree (git worktree add DIR COMMIT)"
            elif field.startswith("git"):  # git_dirty, git_diff: what was uncommitted
                how = "that commit and the same uncommitted changes"
            else:
                how = "those versions"
            raise ScenarioError(
                f"{out}: holds runs of {field} {', '.join(map(str, theirs))}, and this tree is {value}; "
                f"resume it with {how}, or write elsewhere with --out"
            )


def refuse_other_plugins(frame: pd.DataFrame, out: Path) -> None:
    """A results file holds one version of each plugin's code: a sweep resumed after a
    controller, server or world hook plugin changed would mix two in one file."""
    kinds = (("controller", "algorithm", registry.resolve), ("server", "server_strategy", strategies.resolve))
    kinds += (("hook", "hook", hooks.resolve),)
    for prefix, column, resolve in kinds:
        source = f"{prefix}_source"
        if source not in frame or column not in frame:
            continue
        ran = frame[frame[source].notna()]
        for name, rows in ran.groupby(column):
            now = resolve(name)
            versions = rows[f"{prefix}_version"] if f"{prefix}_version" in rows else [None] * len(rows)
            theirs = sorted({(_text(v), _text(h)) for v, h in zip(versions, rows[source])})
            if theirs != [(_text(now.version), _text(now.source))]:
                was = ", ".join(f"{v} (source {h})" for v, h in theirs)
                raise ScenarioError(
                    f"{out}: holds runs of {prefix} {name!r} {was}, and the one installed is {now.version} "
                    f"(source {now.source}); resume it with that code, or write elsewhere with --out"
                )


def _text(value) -> str:
    return "none" if value is None or (isinstance(value, float) and math.isnan(value)) else str(value)


def read_rows(path: Path) -> pd.DataFrame:
    """The rows of a results file to resume, or none for a new one: a file that is not one
    is refused before anything runs, so that it is never overwritten."""
    if not path.exists():
        return pd.DataFrame()
    try:
        frame = pd.read_parquet(path)
    except Exception as exc:  # pyarrow's errors for a file that is not Parquet vary by version
        raise ScenarioError(
            f"{path}: not a whole Parquet file ({type(exc).__name__}), so not a results file to resume; "
            "move it aside, or give --out a new file"
        ) from None
    if "trial_key" not in frame:
        raise ScenarioError(
            f"{path}: a Parquet file, but not a results file of forage sweep (no trial_key column); "
            "give --out a new file"
        )
    return frame


def write_rows(path: Path, frame: pd.DataFrame) -> None:
    tmp = path.with_name(path.name + ".tmp")
    frame.to_parquet(tmp, index=False)
    os.replace(tmp, path)  # atomic: a killed sweep never leaves half a file


def _identity(key: str, values) -> tuple[str, ...]:
    """A trial's row: its key and its coordinates. Two variants can be the very same
    scenario (an ablation's "-m" may equal a "+m"): each still needs its own row."""
    return (key, *map(str, values))


def _stored(frame: pd.DataFrame, axes: list[str]) -> set[tuple[str, ...]]:
    if not len(frame):
        return set()
    cols = [frame[f"axis.{a}"] if f"axis.{a}" in frame else [None] * len(frame) for a in axes]
    return {_identity(key, values) for key, *values in zip(frame["trial_key"], *cols)}


def resumable(sweep: Sweep, out: Path) -> pd.DataFrame:
    """The rows of ``out`` this sweep keeps: its finished trials, of this scenario and tree."""
    done = read_rows(out)
    refuse_other_base(sweep, done, out)
    if "error" in done:  # failed trials are run again
        done = done[done["error"].isna()].reset_index(drop=True)
    refuse_other_code(done, out)
    refuse_other_plugins(done, out)
    return done


class SweepInterrupted(Exception):
    """Ctrl-C in a sweep: ``kept`` of the ``total`` trials it had to run were written."""

    def __init__(self, kept: int, total: int, out: Path):
        super().__init__(f"interrupted: {kept} of {total} trials kept in {out}; run it again to go on")
        self.kept, self.total, self.out = kept, total, out


def run_sweep(
    sweep: Sweep,
    out: str | Path,
    workers: int = 2,
    harness: str = "inprocess",
    dask: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    flush_s: float = FLUSH_S,
) -> pd.DataFrame:
    """Run the trials not yet in ``out``; return all rows."""
    out = Path(out)
    done = resumable(sweep, out)
    have = _stored(done, [name for name, _ in sweep.axes])
    todo = [t for t in sweep.trials() if _identity(t.key, [v for _, v in t.coords]) not in have]
    rows: list[dict[str, Any]] = []
    last_flush = time.monotonic()
    total = len(todo)

    def flush(frame: pd.DataFrame) -> pd.DataFrame:
        if rows:
            frame = pd.concat([frame, pd.DataFrame(rows)], ignore_index=True)
            rows.clear()
            write_rows(out, frame)
        return frame

    # twins (variants that are the very same scenario, as an ablation's "-m" may be a "+m")
    # run once and give each its row
    twins: dict[str, list[Trial]] = {}
    for t in todo:
        twins.setdefault(t.key, []).append(t)
    if progress:
        progress(0, total)
    k = 0
    try:
        for trial, record in _execute([ts[0] for ts in twins.values()], workers, harness, dask):
            for twin in twins[trial.key]:
                rows.append(flat_row(twin, record, sweep.name))
                k += 1
                if progress:
                    progress(k, total)
            if time.monotonic() - last_flush >= flush_s:
                done = flush(done)
                last_flush = time.monotonic()
    except KeyboardInterrupt:
        flush(done)  # the trials that finished are kept: a rerun goes on from them
        raise SweepInterrupted(k, total, out) from None
    return flush(done)


def _execute(todo: list[Trial], workers: int, harness: str, dask: str | None):
    """(trial, record) as each finishes: on a Dask cluster, in local worker processes, or here."""
    if not todo:
        return
    if dask:
        yield from _on_dask(todo, harness, dask)
    elif workers <= 1:
        for t in todo:
            yield t, run_guarded(t.scenario, harness)
    else:
        yield from _in_workers(todo, workers, harness)


def _on_dask(todo: list[Trial], harness: str, dask: str):
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise ScenarioError("--dask: install the extra first: pip install 'swarm-forage[dask]'") from None
    with Client(dask) as client:
        futures = {client.submit(run_guarded, t.scenario, harness, pure=False): t for t in todo}
        for fut in as_completed(futures):
            yield futures[fut], _result(fut, futures[fut])


def _in_workers(todo: list[Trial], workers: int, harness: str):
    """At most two trials a worker in flight, so a killed sweep has little to redo."""
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
        pending = {}
        it = iter(todo)
        for t in itertools.islice(it, workers * 2):
            pending[pool.submit(run_guarded, t.scenario, harness)] = t
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                t = pending.pop(fut)
                yield t, _result(fut, t)
                nxt = next(it, None)
                if nxt is not None:
                    pending[pool.submit(run_guarded, nxt.scenario, harness)] = nxt


def _result(fut, trial: Trial) -> dict[str, Any]:
    """A finished future's record; a worker that died with it (killed, out of memory) is
    that trial's failure."""
    try:
        return fut.result()
    except Exception as exc:
        return failed(trial.scenario, exc)
