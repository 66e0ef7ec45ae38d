"""Run CPFA-ARGoS in ARGoS on our layouts and write the runs as records of our format.

For each seed, our engine's own layout for that scenario and seed (world.core's
place_resources on the trial's layout stream) goes to a layout file, the foot-bots start
on our start lattice with heading 0, and CPFA-ARGoS runs with our scenario's CPFA
parameters (the canonical preset is CPFA-ARGoS's own set) through our loop functions
(scripts/argos/loop). The runs go to Parquet as records like ours: scenario fields,
per-resource times, completion, the fraction times, and provenance naming both ARGoS
commits beside ours.

    python scripts/argos/run.py --build ~/argos-build --distribution random --seeds 0-9 \\
        --out results/argos.parquet [--robots 16 --arena 14 --resources 48]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from protocol.provenance import provenance  # noqa: E402
from protocol.record import fraction_times  # noqa: E402
from protocol.scenario import Scenario  # noqa: E402
from protocol.seeds import LAYOUT, streams  # noqa: E402
from world.core import place_resources, start_lattice  # noqa: E402

WALL_M = 0.05  # thickness of the four walls, inside the arena's edge


def scenario_of(args: argparse.Namespace, seed: int) -> Scenario:
    return Scenario(
        algorithm="cpfa",
        preset="canonical",
        robots=args.robots,
        arena_m=args.arena,
        resources=args.resources,
        distribution=args.distribution,
        seed=seed,
        time_limit_s=args.time_limit,
    )


def layout(sc: Scenario) -> np.ndarray:
    """Our engine's resource positions for this scenario and seed."""
    return place_resources(sc, streams(sc.seed, sc.robots)[LAYOUT])


def experiment_xml(sc: Scenario, build: Path, layout_file: Path, out_file: Path) -> str:
    """An ARGoS experiment file for one trial: our arena, start lattice and parameters."""
    p, c = sc.params, sc.params.cpfa
    half = sc.arena_m / 2
    robots = "\n".join(
        f'    <foot-bot id="fb{i}"><body position="{x:.6f},{y:.6f},0" orientation="0,0,0"/>'
        f'<controller config="CPFA"/></foot-bot>'
        for i, (x, y) in enumerate(start_lattice(sc.robots, p.robot.start_spacing_m))
    )
    walls = "\n".join(
        f'    <box id="wall{k}" size="{sx},{sy},0.5" movable="false">'
        f'<body position="{px},{py},0" orientation="0,0,0"/></box>'
        for k, (sx, sy, px, py) in enumerate(
            (
                (sc.arena_m, WALL_M, 0, half - WALL_M / 2),
                (sc.arena_m, WALL_M, 0, -half + WALL_M / 2),
                (WALL_M, sc.arena_m, half - WALL_M / 2, 0),
                (WALL_M, sc.arena_m, -half + WALL_M / 2, 0),
            )
        )
    )
    ticks = round(1 / p.world.tick_s)
    return f"""<?xml version="1.0" ?>
<argos-configuration>
  <framework>
    <system threads="0"/>
    <experiment length="0" ticks_per_second="{ticks}" random_seed="{sc.seed + 1}"/>
  </framework>
  <controllers>
    <CPFA_controller id="CPFA" library="{build}/cpfa/source/CPFA/libCPFA_controller">
      <actuators><differential_steering implementation="default"/></actuators>
      <sensors>
        <footbot_proximity implementation="default" show_rays="false"/>
        <positioning implementation="default"/>
        <footbot_motor_ground implementation="rot_z_only"/>
      </sensors>
      <params>
        <settings TargetDistanceTolerance="{p.robot.arrival_m}" TargetAngleTolerance="{p.robot.turn_tolerance_rad}"
                  FoodDistanceTolerance="{p.sensing.reach_m}" NestDistanceTolerance="{p.robot.arrival_m}"
                  NestAngleTolerance="{p.robot.turn_tolerance_rad}" SearchStepSize="{p.search.step_m}"
                  RobotForwardSpeed="{p.robot.speed_mps * 100}" RobotRotationSpeed="8.0"
                  DestinationNoiseStdev="0.0" PositionNoiseStdev="0.0" ResultsDirectoryPath="results/"/>
      </params>
    </CPFA_controller>
  </controllers>
  <loop_functions library="{build}/loop/libforage_layout_loop_functions" label="forage_layout_loop_functions">
    <layout file="{layout_file}" out="{out_file}"/>
    <CPFA ProbabilityOfSwitchingToSearching="{c.p_switch_search}" ProbabilityOfReturningToNest="{c.p_give_up}"
          UninformedSearchVariation="{c.uninformed_sigma_deg}" RateOfInformedSearchDecay="{c.informed_decay}"
          RateOfSiteFidelity="{c.site_fidelity_rate}" RateOfLayingPheromone="{c.lay_pheromone_rate}"
          RateOfPheromoneDecay="{c.pheromone_decay}" PrintFinalScore="0"/>
    <settings MaxSimTimeInSeconds="{math.ceil(sc.time_limit_s)}" MaxSimCounter="1" VariableFoodPlacement="0"
              OutputData="0" DrawDensityRate="4" DrawIDs="0" DrawTrails="0" DrawTargetRays="0"
              FoodDistribution="0" FoodItemCount="{sc.resources}" NumberOfClusters="4" ClusterWidthX="8"
              ClusterLengthY="8" PowerRank="4" FoodRadius="0.05" NestRadius="{p.world.nest_radius_m}"
              NestElevation="0.01"/>
  </loop_functions>
  <arena size="{sc.arena_m},{sc.arena_m},1" center="0,0,0.5">
    <floor id="floor" source="loop_functions" pixels_per_meter="10"/>
{walls}
{robots}
  </arena>
  <physics_engines><dynamics2d id="dyn2d"/></physics_engines>
  <media/>
  <visualization/>
</argos-configuration>
"""


def run_one(sc: Scenario, build: Path, work: Path) -> dict:
    layout_file, out_file, xml = work / "layout.txt", work / "deliveries.json", work / "experiment.xml"
    layout_file.write_text("".join(f"{x:.9f} {y:.9f}\n" for x, y in layout(sc)))
    xml.write_text(experiment_xml(sc, build, layout_file, out_file))
    lib = build / "prefix" / "lib" / "argos3"
    env = dict(os.environ, LD_LIBRARY_PATH=str(lib), ARGOS_PLUGIN_PATH=str(lib))
    t0 = time.perf_counter()
    done = subprocess.run(
        [str(build / "prefix" / "bin" / "argos3"), "-n", "-c", str(xml)], cwd=work, env=env, capture_output=True
    )
    wall_s = time.perf_counter() - t0
    if done.returncode != 0 or not out_file.exists():
        raise RuntimeError(f"argos3 failed on seed {sc.seed}: {done.stderr.decode(errors='replace')[-2000:]}")
    return record(sc, json.loads(out_file.read_text()), wall_s, build)


def record(sc: Scenario, got: dict, wall_s: float, build: Path) -> dict:
    """An ARGoS run as a record of our format (protocol.record.build_record's fields that
    ARGoS can give: no distance, no counters)."""
    times = sorted(float(t) for t in got["delivery_s"])
    complete = len(times) == sc.resources
    versions = dict(line.split(" ", 1) for line in (build / "versions.txt").read_text().splitlines() if line)
    return {
        "algorithm": sc.algorithm,
        "preset": sc.preset,
        "seed": sc.seed,
        "robots": sc.robots,
        "arena_m": sc.arena_m,
        "resources": sc.resources,
        "distribution": sc.distribution,
        "time_limit_s": sc.time_limit_s,
        "scenario_hash": sc.hash(),
        "harness": "argos",
        "collected": len(times),
        "completion_time_s": times[-1] if complete else None,
        "censored": not complete,
        "fraction_times_s": fraction_times(times, sc.resources),
        "collection_times_s": times,
        "sim_time_s": float(got["sim_time_s"]),
        "wall_s": wall_s,
        "argos_commit": versions.get("argos3"),
        "cpfa_argos_commit": versions.get("cpfa-argos"),
        **provenance(),
    }


def seeds(text: str) -> list[int]:
    a, _, b = text.partition("-")
    return list(range(int(a), int(b or a) + 1))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", required=True, type=Path, help="build.sh's BUILD_DIR")
    ap.add_argument("--distribution", default="random", choices=("random", "clustered", "powerlaw"))
    ap.add_argument("--seeds", default="0-9", help="a range, e.g. 0-99")
    ap.add_argument("--robots", type=int, default=16)
    ap.add_argument("--arena", type=float, default=14.0)
    ap.add_argument("--resources", type=int, default=48)
    ap.add_argument("--time-limit", type=float, default=Scenario().time_limit_s)
    ap.add_argument("--out", required=True, type=Path)
    args = ap.parse_args()
    build = args.build.expanduser().resolve()
    rows = []
    for seed in seeds(args.seeds):
        sc = scenario_of(args, seed)
        with tempfile.TemporaryDirectory(prefix="forage-argos-") as work:
            rec = run_one(sc, build, Path(work))
        rows.append(rec)
        print(
            f"seed {seed}: {rec['collected']}/{sc.resources} by {rec['completion_time_s']} s, "
            f"{rec['sim_time_s'] / rec['wall_s']:.0f} simulated s a wall s",
            flush=True,
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_parquet(args.out, index=False)
    print(f"{len(rows)} records in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
