"""What a results row was run on apart from its sweep's axes, so that unlike rows are never pooled.

A row's base is its scenario's fields and parameters less the sweep's axes, the
algorithm and the seed (with the layout a sweep's ``layouts`` replays for that seed).
Rows of one base are one comparison; ``forage report`` gives each base a table of its
own, and ``forage sweep`` will not add a different base's rows to a file. In a sweep of
variants, the parameters that differ between variants are theirs, not the base's.
"""

from __future__ import annotations

import json
from typing import Any

import pandas as pd

SCENARIO_COLUMNS = ("preset", "robots", "arena_m", "resources", "distribution", "cell_m", "time_limit_s")
NOT_BASE = {"algorithm", "seed", "world.layout"}  # a replayed layout is its seed's, as the seed is


def row_base(fields: dict[str, Any], overrides: dict[str, Any], drop: set[str]) -> dict[str, Any]:
    """The base of one row (or of a sweep's base scenario): its fields and parameters
    but those in ``drop``."""
    base = {k: fields[k] for k in SCENARIO_COLUMNS if k in fields and k not in drop}
    base.update({k: v for k, v in sorted(overrides.items()) if k not in drop})
    return base


def _overrides(frame: pd.DataFrame) -> list[dict[str, Any]]:
    if "overrides" not in frame:
        return [{} for _ in range(len(frame))]
    return [json.loads(o) if isinstance(o, str) else {} for o in frame["overrides"]]


def dropped(frame: pd.DataFrame, overrides: list[dict[str, Any]]) -> set[str]:
    """What is not a row's base in this frame: its axes, the algorithm and the seed, and
    in a sweep of variants the parameters that are not the same in all its rows."""
    drop = NOT_BASE | {c[len("axis.") :] for c in frame.columns if c.startswith("axis.")}
    if "axis.variant" in frame:
        keys = set().union(*overrides) if overrides else set()
        drop |= {k for k in keys if len({json.dumps(o.get(k)) for o in overrides}) > 1}
    return drop


def bases(frame: pd.DataFrame) -> pd.Series:
    """Each row's base as JSON text (equal text: one comparison)."""
    overrides = _overrides(frame)
    drop = dropped(frame, overrides)
    rows = frame.to_dict("records")
    return pd.Series(
        [json.dumps(row_base(r, o, drop), sort_keys=True, default=str) for r, o in zip(rows, overrides)],
        index=frame.index,
    )


def difference(a: dict[str, Any], b: dict[str, Any]) -> str:
    """The first field in which two bases differ, as ``name: a against b``."""
    for k in sorted(set(a) | set(b)):
        if a.get(k) != b.get(k):
            return f"{k}: {a.get(k, 'unset')!r} against {b.get(k, 'unset')!r}"
    return ""


def label(base: dict[str, Any], others: list[dict[str, Any]]) -> str:
    """A base by what sets it apart from the others: ``robots = 4, arena_m = 6.0``."""
    keys = sorted({k for o in others for k in set(base) | set(o) if base.get(k) != o.get(k)})
    return ", ".join(f"{k} = {base.get(k, 'unset')!r}" for k in keys) or "the same base"
