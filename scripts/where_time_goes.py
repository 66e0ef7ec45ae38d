"""Where the time goes, layout by layout, in ARGoS and in our world under the argos
profile: Experiment II's first 30 random layouts (the paper's set, 16 robots, 14 m, 48
resources), CPFA and GCFA, with the walls and without (where_argos.toml and
where_profile.toml: the same layouts in both worlds and both setups), and in our world
under the model of the edge too (where_model.toml: search.edge_target = "held").

    python scripts/where_time_goes.py > docs/results/where_time_goes.md

The first table splits each run's time at its 50 % and 90 % deliveries and sets each
part beside ARGoS's on the same layout (a paired ratio of medians, ours over ARGoS, with
a paired bootstrap 95 % CI). The second looks at the last tenth's resources, the last 5
of 48 delivered: how far they lay from the nest and from the arena's edge, how many of
them are among the other world's last 5 on the same layout, and how many robots took
them. The third splits each layout's resources by where they lay, within 1 m of the
arena's edge or further in (the same resources in both worlds), and sets the median
time each part was delivered at beside ARGoS's. The last two are the runs' time use
(world.time_use, docs/worlds.md; in ARGoS our loop functions tally it by the same
definitions): the share of the robots' time in each phase, at the edge and avoiding; and
GCFA's blocks, what a block yields and what it costs, medians over the layouts.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from experiments.report import load  # noqa: E402
from experiments.stats import paired_ratio_ci  # noqa: E402

RESULTS = Path(__file__).resolve().parent.parent / "experiments" / "fidelity" / "results"
WORLDS = (("ARGoS", "where_argos"), ("ours", "where_profile"), ("ours, edge held", "where_model"))
OURS = [w for w, _ in WORLDS[1:]]  # each set beside ARGoS
SETUPS = ((True, "walls"), (False, "no walls"))
ALGORITHMS = ("cpfa", "gcfa")
PARTS = (("to 50 %", 0, 5), ("50 % to 90 %", 5, 9), ("last tenth", 9, 10))  # fraction_times_s indices
LAST = 5  # the last tenth of 48 resources, rounded up
EDGE_M = 1.0  # "near the edge": within this of the arena's edge
SEED = 20261225  # the bootstrap's generator


def runs(name: str) -> dict[tuple[bool, str], pd.DataFrame]:
    """A batch's runs by (walls, algorithm), indexed by seed index."""
    frame = load(RESULTS / f"{name}.parquet")
    return {
        (bool(walls), alg): group.set_index("seed_index").sort_index()
        for (walls, alg), group in frame.groupby(["axis.world.walls", "algorithm"])
    }


def parts(frame: pd.DataFrame) -> dict[str, pd.Series]:
    """Each run's time in each part, by seed index (a tenth not reached ends at the limit)."""
    out = {}
    for label, lo, hi in PARTS:
        start = frame["fraction_times_s"].map(lambda f, lo=lo: 0.0 if lo == 0 else f[lo - 1])
        end = frame.apply(lambda r, hi=hi: r["fraction_times_s"][hi - 1], axis=1)
        out[label] = (end.fillna(frame["time_limit_s"]) - start.fillna(frame["time_limit_s"])).astype(float)
    return out


def from_edge(xy: np.ndarray, half: float) -> np.ndarray:
    """Each (x, y)'s distance to the nearest edge of the square arena of half-side ``half``."""
    return half - np.abs(xy).max(axis=1)


def deliveries(row) -> list[list]:
    """A run's deliveries, [time_s, robot, boot, x, y] each (JSON text in a results file)."""
    return json.loads(row["deliveries"]) if isinstance(row["deliveries"], str) else list(row["deliveries"])


def last_tenth(row) -> list[list]:
    """A run's last LAST deliveries (none for a run that did not deliver them all)."""
    d = deliveries(row)
    return d[-LAST:] if len(d) == row["resources"] else []


def ratio_cell(ours: pd.Series, argos: pd.Series, rng) -> str:
    both = ours.index.intersection(argos.index)
    r, lo, hi = paired_ratio_ci(ours[both], argos[both], rng)
    return f"{np.median(argos[both]):,.0f} / {np.median(ours[both]):,.0f}, {r:.2f} [{lo:.2f}–{hi:.2f}]"


def time_table(batches, rng) -> list[str]:
    lines = [
        "| setup | algorithm | world | layouts | completion: ARGoS / ours (s), ours / ARGoS [95 % CI] | "
        + " | ".join(f"{label}: ARGoS / ours (s), ratio" for label, _, _ in PARTS)
        + " |",
        "|---|---|---|---|---|" + "---|" * len(PARTS),
    ]
    for walls, setup in SETUPS:
        for alg in ALGORITHMS:
            argos = batches["ARGoS"][(walls, alg)]
            for world in OURS:
                ours = batches[world][(walls, alg)]
                cells = [ratio_cell(ours["completion"], argos["completion"], rng)]
                a_parts, o_parts = parts(argos), parts(ours)
                cells += [ratio_cell(o_parts[label], a_parts[label], rng) for label, _, _ in PARTS]
                n = len(ours.index.intersection(argos.index))
                lines.append(f"| {setup} | {alg.upper()} | {world} | {n} | " + " | ".join(cells) + " |")
    return lines


def last_table(batches) -> list[str]:
    lines = [
        f"| setup | algorithm | world | from the nest (m) | from the edge (m) | within {EDGE_M:g} m of the edge | "
        f"also among the other world's last {LAST} (ARGoS's: ours) | robots that took them |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for walls, setup in SETUPS:
        for alg in ALGORITHMS:
            lasts = {w: batches[w][(walls, alg)].apply(last_tenth, axis=1) for w, _ in WORLDS}
            for world, _ in WORLDS:
                other = lasts["ours" if world == "ARGoS" else "ARGoS"]  # ARGoS's: beside ours
                near, edge, close, shared, robots = [], [], [], [], []
                half = batches[world][(walls, alg)]["arena_m"].iloc[0] / 2
                for index, last in lasts[world].items():
                    if not last:
                        continue
                    xy = np.array([[d[3], d[4]] for d in last])
                    near.append(np.median(np.hypot(xy[:, 0], xy[:, 1])))
                    to_edge = from_edge(xy, half)
                    edge.append(np.median(to_edge))
                    close.append(np.mean(to_edge <= EDGE_M))
                    robots.append(len({d[1] for d in last}))
                    if index in other.index and other[index]:
                        theirs = {(round(d[3], 4), round(d[4], 4)) for d in other[index]}
                        shared.append(sum((round(d[3], 4), round(d[4], 4)) in theirs for d in last))
                lines.append(
                    f"| {setup} | {alg.upper()} | {world} | {np.median(near):.2f} | {np.median(edge):.2f} | "
                    f"{np.mean(close):.0%} | {np.median(shared):.0f} of {LAST} | {np.median(robots):.0f} |"
                )
    return lines


def by_place(row, half: float) -> tuple[float, float]:
    """A run's median delivery time of the resources within EDGE_M of the edge, and of
    the others (NaN for a run that did not deliver them all)."""
    if row["censored"]:
        return float("nan"), float("nan")
    d = deliveries(row)
    t = np.array([x[0] for x in d])
    edge = from_edge(np.array([[x[3], x[4]] for x in d]), half) <= EDGE_M
    return float(np.median(t[edge])), float(np.median(t[~edge]))


def edge_share(row, half: float) -> float:
    """The share of a run's deliveries (its layout's resources, when all came in) that lay
    within EDGE_M of the edge."""
    d = deliveries(row)
    return float(np.mean(from_edge(np.array([[x[3], x[4]] for x in d]), half) <= EDGE_M))


def place_table(batches, rng) -> list[str]:
    lines = [
        f"| setup | algorithm | world | resources within {EDGE_M:g} m of the edge | theirs: ARGoS / ours (s), "
        "ours / ARGoS [95 % CI] | the others': ARGoS / ours (s), ours / ARGoS [95 % CI] |",
        "|---|---|---|---|---|---|",
    ]
    for walls, setup in SETUPS:
        for alg in ALGORITHMS:
            got = {}
            for world, _ in WORLDS:
                frame = batches[world][(walls, alg)]
                half = frame["arena_m"].iloc[0] / 2
                pairs = frame.apply(lambda r, half=half: by_place(r, half), axis=1)
                got[world] = (pairs.map(lambda p: p[0]).dropna(), pairs.map(lambda p: p[1]).dropna())
            for world in OURS:
                ours = batches[world][(walls, alg)]
                share = ours.apply(lambda r: edge_share(r, r["arena_m"] / 2), axis=1).median()
                cells = [ratio_cell(got[world][k], got["ARGoS"][k], rng) for k in (0, 1)]
                lines.append(f"| {setup} | {alg.upper()} | {world} | {share:.0%} | " + " | ".join(cells) + " |")
    return lines


PHASES = ("departing", "to_block", "spiral", "searching", "returning", "nest")


def use(row) -> dict:
    """A run's time use (JSON text in a results file)."""
    return json.loads(row["time_use"]) if isinstance(row["time_use"], str) else dict(row["time_use"])


def robot_s(u: dict) -> float:
    return sum(v for k, v in u.items() if k.startswith("use.") and k.count(".") == 1 and k != "use.outside_s")


def budget_table(batches) -> list[str]:
    lines = [
        "| setup | algorithm | world | " + " | ".join(PHASES) + " | at the edge | of the spiral at the edge "
        "| past the forage range | avoidance steps a robot-minute |",
        "|---|---|---|" + "---|" * (len(PHASES) + 4),
    ]
    for walls, setup in SETUPS:
        for alg in ALGORITHMS:
            for world, _ in WORLDS:
                us = [use(r) for _, r in batches[world][(walls, alg)].iterrows()]

                def median(f, us=us):
                    return np.median([f(u) for u in us])

                cells = [f"{median(lambda u, p=p: u.get(f'use.{p}_s', 0) / robot_s(u)):.0%}" for p in PHASES]
                edge = median(lambda u: sum(v for k, v in u.items() if k.startswith("use.edge.")) / robot_s(u))
                spiral = median(lambda u: u.get("use.edge.spiral_s", 0) / u["use.spiral_s"]) if alg == "gcfa" else None
                cells += [f"{edge:.0%}", "—" if spiral is None else f"{spiral:.0%}"]
                cells += [f"{median(lambda u: u['use.outside_s'] / robot_s(u)):.1%}"]
                cells += [f"{median(lambda u: 60 * u['avoids'] / robot_s(u)):.1f}"]
                lines.append(f"| {setup} | {alg.upper()} | {world} | " + " | ".join(cells) + " |")
    return lines


BLOCK_COLUMNS = (  # (heading, the figure of one run's time use)
    ("blocks reached", lambda u: u["blocks_reached"]),
    ("finds a block", lambda u: u["finds.spiral"] / u["blocks_reached"]),
    ("give-ups a block", lambda u: u.get("give_ups.spiral", 0) / u["blocks_reached"]),
    ("finished a block", lambda u: u.get("blocks_finished", 0) / u["blocks_reached"]),
    ("s to reach one", lambda u: u["use.to_block_s"] / u["blocks_reached"]),
    ("s in one", lambda u: u["use.spiral_s"] / u["blocks_reached"]),
    ("finds a spiral robot-hour", lambda u: 3600 * u["finds.spiral"] / u["use.spiral_s"]),
    ("finds a walking robot-hour", lambda u: 3600 * u.get("finds.searching", 0) / u["use.searching_s"]),
)


def block_table(batches) -> list[str]:
    lines = [
        "| setup | world | " + " | ".join(h for h, _ in BLOCK_COLUMNS) + " |",
        "|---|---|" + "---|" * len(BLOCK_COLUMNS),
    ]
    for walls, setup in SETUPS:
        for world, _ in WORLDS:
            us = [use(r) for _, r in batches[world][(walls, "gcfa")].iterrows()]
            cells = [np.median([f(u) for u in us]) for _, f in BLOCK_COLUMNS]
            shown = [f"{c:,.0f}" if c >= 10 else f"{c:.2f}" for c in cells]
            lines.append(f"| {setup} | {world} | " + " | ".join(shown) + " |")
    return lines


def table() -> str:
    rng = np.random.default_rng(SEED)
    batches = {world: runs(name) for world, name in WORLDS}
    tables = [time_table(batches, rng), last_table(batches), place_table(batches, rng)]
    tables += [budget_table(batches), block_table(batches)]
    return "\n\n".join("\n".join(t) for t in tables) + "\n"


if __name__ == "__main__":
    sys.stdout.write(table())
