"""Run CPFA and GCFA in ARGoS on our layouts and write the runs as records of our format.

For each trial of a sweep file, our engine's own layout for that scenario and seed (world.core's
place_resources on the trial's layout stream) goes to a layout file, the foot-bots start
on our start lattice with heading 0, and the trial's algorithm runs with our scenario's
parameters through our loop functions (scripts/argos/loop). A CPFA trial runs CPFA-ARGoS's
own controller when its set is one CPFA-ARGoS can run (Ps and Pr drawn every 0.5 s, the
spread informed turn: the canonical preset); otherwise, and with --ours, it runs our
controller (scripts/argos/gcfa) with the grid off. A GCFA trial runs our controller. The
runs go to Parquet as records like ours: scenario fields, per-resource times, completion,
the fraction times, the controller, and provenance naming both ARGoS commits beside ours.

    python scripts/argos/run.py --build ~/argos-build --sweep experiments/fidelity/cpfa_argos.toml \\
        --out results/cpfa_argos.parquet [--indices 0-49] [--jobs 2] [--keep DIR] [--ours]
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
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from experiments.argos_records import record_from_log, versions_of  # noqa: E402
from experiments.sweep import flat_row, read_rows, write_rows  # noqa: E402
from experiments.sweep_file import load_sweep  # noqa: E402
from protocol.scenario import Scenario, layout_text  # noqa: E402
from protocol.seeds import LAYOUT, streams  # noqa: E402
from world.core import place_resources, start_lattice  # noqa: E402
from world.cpfa_argos_layouts import cluster_shape  # noqa: E402

WALL_M = 0.05  # thickness of the four walls, inside the arena's edge


def argos_seed(seed: int) -> int:
    """ARGoS's random seed from ours: a 32-bit number, never 0 (0 seeds ARGoS from the clock)."""
    return seed % 0xFFFFFFFF + 1


FOOD_DISTRIBUTION = {"random": 0, "clustered": 1, "powerlaw": 2}  # CPFA-ARGoS's codes


def own_placement(sc: Scenario) -> bool:
    """Whether CPFA-ARGoS's generator places the resources (world.placement = cpfa_argos,
    the argos_shipped profile), rather than our engine's layout file."""
    return sc.params.world.placement == "cpfa_argos"


def layout(sc: Scenario) -> np.ndarray:
    """Our engine's resource positions for this scenario and seed."""
    return place_resources(sc, streams(sc)[LAYOUT])


CPFA_ARGOS, OURS_CPFA, OURS_GCFA = "CPFA-ARGoS", "ours, grid off", "ours, grid on"


def controller_for(sc: Scenario, ours: bool = False) -> str:
    """Which controller runs a trial: CPFA-ARGoS for a CPFA set it can run, else ours."""
    if sc.algorithm == "gcfa":
        return OURS_GCFA
    if sc.algorithm != "cpfa":
        raise ValueError(f"ARGoS runs cpfa and gcfa, not {sc.algorithm}")
    c = sc.params.cpfa
    runnable = c.switch_gate_s == 0.5 and c.give_up_gate_s == 0.5 and c.informed_turn == "spread"
    return CPFA_ARGOS if runnable and not ours else OURS_CPFA


def controller_xml(sc: Scenario, build: Path, controller: str) -> str:
    p, c, g = sc.params, sc.params.cpfa, sc.params.gcfa
    settings = f"""<settings TargetDistanceTolerance="{p.robot.arrival_m}"
                  TargetAngleTolerance="{p.robot.turn_tolerance_rad}" FoodDistanceTolerance="{p.sensing.reach_m}"
                  NestDistanceTolerance="{p.robot.arrival_m}"
                  NestAngleTolerance="{p.robot.turn_tolerance_rad}" SearchStepSize="{p.search.step_m}"
                  RobotForwardSpeed="{p.robot.speed_mps * 100}" RobotRotationSpeed="8.0"
                  DestinationNoiseStdev="0.0" PositionNoiseStdev="0.0" ResultsDirectoryPath="results/"/>"""
    sensors = """<actuators><differential_steering implementation="default"/></actuators>
      <sensors>
        <footbot_proximity implementation="default" show_rays="false"/>
        <positioning implementation="default"/>
        <footbot_motor_ground implementation="rot_z_only"/>
      </sensors>"""
    if controller == CPFA_ARGOS:
        return f"""<CPFA_controller id="CPFA" library="{build}/cpfa/source/CPFA/libCPFA_controller">
      {sensors}
      <params>
        {settings}
      </params>
    </CPFA_controller>"""
    grid = "true" if controller == OURS_GCFA else "false"
    return f"""<gcfa_controller id="CPFA" library="{build}/gcfa/libforage_gcfa">
      {sensors}
      <params>
        {settings}
        <gcfa grid="{grid}" queue_max="{g.queue_max}" log_interval_s="{g.log_interval_s}"
              spiral_radius_m="{g.spiral_radius_m}" spiral_give_up="{str(g.spiral_give_up).lower()}"
              spiral_arrival_m="{p.search.arrival_m}" switch_gate_s="{c.switch_gate_s}"
              give_up_gate_s="{c.give_up_gate_s}" informed_turn="{c.informed_turn}"/>
      </params>
    </gcfa_controller>"""


def loop_xml(sc: Scenario, build: Path, controller: str, layout_file: Path, out_file: Path) -> str:
    p, c, g = sc.params, sc.params.cpfa, sc.params.gcfa
    if controller == CPFA_ARGOS:
        library, label, grid = f"{build}/loop/libforage_layout_loop_functions", "forage_layout_loop_functions", ""
    else:
        library, label = f"{build}/gcfa/libforage_gcfa", "gcfa_loop_functions"
        grid = (
            f'\n    <gcfa cell_m="{sc.cell_m}" block_cells="{g.block_cells}" '
            f'reserve_block="{str(g.reserve_block).lower()}" out="{out_file.parent / "grid.json"}"/>'
        )
    head = f'<loop_functions library="{library}" label="{label}">'
    kind, (cols, rows), where = 0, (8, 8), f'file="{layout_file}"'
    if own_placement(sc):  # CPFA-ARGoS places them, and the loop functions write them out
        kind, where = FOOD_DISTRIBUTION[sc.distribution], f'placed="{layout_file}"'
        cols, rows = cluster_shape(sc.resources) if sc.distribution == "clustered" else (8, 8)
    food = f'FoodDistribution="{kind}" FoodItemCount="{sc.resources}" NumberOfClusters="4" '
    food += f'ClusterWidthX="{cols}" ClusterLengthY="{rows}"'
    return f"""{head}
    <layout {where} out="{out_file}"/>{grid}
    <CPFA ProbabilityOfSwitchingToSearching="{c.p_switch_search}" ProbabilityOfReturningToNest="{c.p_give_up}"
          UninformedSearchVariation="{c.uninformed_sigma_deg}" RateOfInformedSearchDecay="{c.informed_decay}"
          RateOfSiteFidelity="{c.site_fidelity_rate}" RateOfLayingPheromone="{c.lay_pheromone_rate}"
          RateOfPheromoneDecay="{c.pheromone_decay}" PrintFinalScore="0"/>
    <settings MaxSimTimeInSeconds="{math.ceil(sc.time_limit_s)}" MaxSimCounter="1" VariableFoodPlacement="0"
              OutputData="0" DrawDensityRate="4" DrawIDs="0" DrawTrails="0" DrawTargetRays="0"
              {food} PowerRank="4" FoodRadius="0.05" NestRadius="{p.world.nest_radius_m}"
              NestElevation="0.01"/>
  </loop_functions>"""


def experiment_xml(sc: Scenario, build: Path, layout_file: Path, out_file: Path, controller: str = CPFA_ARGOS) -> str:
    """An ARGoS experiment file for one trial: our arena (with walls unless world.walls is
    off), start lattice and parameters."""
    p = sc.params
    half = sc.arena_m / 2
    robots = "\n".join(
        f'    <foot-bot id="fb{i}"><body position="{x:.6f},{y:.6f},0" orientation="0,0,0"/>'
        f'<controller config="CPFA"/></foot-bot>'
        for i, (x, y) in enumerate(start_lattice(sc.robots, p.robot.start_spacing_m))
    )
    walls = (
        ""
        if not p.world.walls
        else "\n".join(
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
    )
    ticks = round(1 / p.world.tick_s)
    return f"""<?xml version="1.0" ?>
<argos-configuration>
  <framework>
    <system threads="0"/>
    <experiment length="0" ticks_per_second="{ticks}" random_seed="{argos_seed(sc.seed)}"/>
  </framework>
  <controllers>
    {controller_xml(sc, build, controller)}
  </controllers>
  {loop_xml(sc, build, controller, layout_file, out_file)}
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


def run_one(sc: Scenario, build: Path, versions: dict[str, str], keep: Path | None = None, ours: bool = False) -> dict:
    """One trial in ARGoS, in a directory of its own, as a record. With ``keep`` (an
    absolute path), the trial's files (layout, experiment, ARGoS's log and deliveries)
    stay in keep/<seed>/."""
    controller = controller_for(sc, ours)
    with tempfile.TemporaryDirectory(prefix="forage-argos-") as tmp:
        work = Path(tmp)
        if keep is not None:
            work = keep / str(sc.seed)
            work.mkdir(parents=True, exist_ok=True)
        layout_file, out_file, xml = work / "layout.txt", work / "deliveries.json", work / "experiment.xml"
        if not own_placement(sc):
            layout_file.write_text("".join(f"{x:.9f} {y:.9f}\n" for x, y in layout(sc)))
        xml.write_text(experiment_xml(sc, build, layout_file, out_file, controller))
        lib = build / "prefix" / "lib" / "argos3"
        env = dict(os.environ, LD_LIBRARY_PATH=str(lib), ARGOS_PLUGIN_PATH=str(lib))
        t0 = time.perf_counter()
        done = subprocess.run(
            [str(build / "prefix" / "bin" / "argos3"), "-n", "-c", str(xml)], cwd=work, env=env, capture_output=True
        )
        wall_s = time.perf_counter() - t0
        (work / "argos.log").write_bytes(done.stdout + done.stderr)
        if done.returncode != 0 or not out_file.exists():
            raise RuntimeError(f"argos3 failed on seed {sc.seed}: {done.stderr.decode(errors='replace')[-2000:]}")
        placed = layout_text(np.loadtxt(layout_file, ndmin=2)) if own_placement(sc) else None
        rec = record_from_log(sc, json.loads(out_file.read_text()), versions, wall_s, controller, placed)
        if (work / "grid.json").exists():  # GCFA's server: the grid it kept
            grid = json.loads((work / "grid.json").read_text())
            rec["final_visits"] = grid["visits_by_cell"]
            rec["counters"] = {k: v for k, v in grid.items() if k not in ("n", "visits_by_cell", "time_use")}
            if sc.params.world.time_use:  # where the time went, as world/time_use.py says
                rec["time_use"] = grid["time_use"]
        return rec


def indices(text: str) -> range:
    a, _, b = text.partition("-")
    return range(int(a), int(b or a) + 1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", required=True, type=Path, help="build.sh's BUILD_DIR")
    ap.add_argument("--sweep", required=True, type=Path, help="a sweep file of CPFA trials")
    ap.add_argument("--indices", default=None, help="seed indices to run, e.g. 0-49 (default: all)")
    ap.add_argument("--jobs", type=int, default=1, help="ARGoS runs at once (each uses one core)")
    ap.add_argument("--keep", type=Path, help="keep each trial's files in KEEP/<seed>/")
    ap.add_argument("--ours", action="store_true", help="run CPFA trials with our controller, grid off")
    ap.add_argument("--out", required=True, type=Path)
    args = ap.parse_args()
    build = args.build.expanduser().resolve()
    versions = versions_of((build / "versions.txt").read_text())
    sweep = load_sweep(args.sweep)
    wanted = indices(args.indices) if args.indices else range(sweep.seeds)
    todo = [t for t in sweep.trials() if t.index in wanted]
    if any(t.scenario.algorithm not in ("cpfa", "gcfa") for t in todo):
        sys.exit(f"{args.sweep}: ARGoS runs CPFA and GCFA only; every trial's algorithm must be cpfa or gcfa")
    keep = args.keep.expanduser().resolve() if args.keep else None  # ARGoS runs inside the trial's directory
    frame = read_rows(args.out)
    have = set(frame["trial_key"]) if len(frame) else set()
    todo = [t for t in todo if t.key not in have]
    print(f"{len(todo)} trials to run, {len(have)} already in {args.out}", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        futures = {pool.submit(run_one, t.scenario, build, versions, keep, args.ours): t for t in todo}
        for fut in as_completed(futures):
            trial, rec = futures[fut], fut.result()
            frame = pd.concat([frame, pd.DataFrame([flat_row(trial, rec, sweep.name)])], ignore_index=True)
            write_rows(args.out, frame)  # after every run: a stopped batch keeps what it ran
            print(
                f"{dict(trial.coords)} index {trial.index}: {rec['collected']}/{rec['resources']} "
                f"by {rec['completion_time_s']} s, {rec['sim_time_s'] / rec['wall_s']:.0f} simulated s a wall s",
                flush=True,
            )
    print(f"{len(frame)} records in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
