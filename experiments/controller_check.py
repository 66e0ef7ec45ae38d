"""``forage check-controller``: what a researcher runs before trusting a controller's results.

Each check runs the controller for real and gives one row (name, held, what was seen):
it meets the API; two in-process runs give one record; a lockstep deployment gives the
in-process record; a paced deployment under a fault plan finishes with its store
audited; every brain's state stays under the memory contract after the trips it asks
for; and every kind of observation (lost and refused replies included) gets an answer
the wire accepts.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

from experiments.engine import Trial, run_trial
from forage_api import MEMORY_AFTER_TRIPS, MEMORY_CAP_BYTES, Observation, ServerReply, state_bytes
from protocol.judge import BrainFault, Judge
from protocol.provenance import PROVENANCE_FIELDS
from protocol.record import behaviour
from protocol.scenario import Params, Scenario, ScenarioError, load_fault_plan
from robot_agent.registry import ControllerError, check

CHAOS = Path(__file__).resolve().parent.parent / "deploy" / "faults" / "chaos.toml"
UNCOMPARED = ("wall_s", *PROVENANCE_FIELDS)


class Row(NamedTuple):
    check: str
    held: bool
    seen: str


def small(algorithm: str, seed: int = 3) -> Scenario:
    """A scenario a check runs in seconds: 4 robots, 12 resources, a 6 m arena."""
    return Scenario(algorithm=algorithm, robots=4, arena_m=6.0, resources=12, seed=seed, time_limit_s=3000.0)


def same(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """The behaviour fields in which two records differ (``a``'s fields; wall time and
    provenance aside)."""
    left, right = behaviour(a), behaviour(b)
    return sorted(k for k in left if k not in UNCOMPARED and left[k] != right.get(k))


def check_api(sc: Scenario) -> Row:
    c = check(sc)
    where = "built-in" if c.built_in else (f"{c.dist} {c.version}" if c.dist else c.root or "on the Python path")
    return Row("meets the API", True, f"{c.cls.__module__}.{c.cls.__name__} ({where}), {len(c.declared)} parameters")


def check_repeatable(sc: Scenario) -> Row:
    a, b = run_trial(sc), run_trial(sc)
    diff = same(a, b)
    return Row("same seed, same record", not diff, collected(a) if not diff else f"differ in {', '.join(diff)}")


def check_lockstep(sc: Scenario) -> Row:
    from deploy.launcher import Launcher
    from deploy.run import run_deployment

    expected = run_trial(sc)
    got = run_deployment(Launcher(sc))
    diff = same(expected, got)
    stalls = got["counters"].get("stalls", 0)
    held = not diff and stalls == 0
    seen = collected(got) if held else f"differ in {', '.join(diff) or '-'}; {stalls} stalls"
    return Row("lockstep deployment = in-process", held, seen)


def check_paced_faults(sc: Scenario, plan: Path = CHAOS, speed: float = 20.0) -> Row:
    from deploy.launcher import Launcher
    from deploy.run import run_deployment
    from protocol.timing import Clock

    faulty = load_fault_plan(plan, sc)
    faulty = faulty.replace(time_limit_s=min(sc.time_limit_s, fault_horizon_s(faulty) + 300.0))
    launcher = Launcher(faulty, clock=Clock.PACED, speed=speed)
    got = run_deployment(launcher)
    audit, procs = got.get("audit", {}), got.get("processes", {})
    died = [e for e in got.get("lives", []) if e[1] == "died"]
    planned = faulty.params.faults.crash_robots
    failed = sorted(f.name for f in launcher.dir.glob("robot*.log") if "Traceback" in f.read_text(errors="replace"))
    problems = []
    if not audit.get("ok"):
        problems.append(f"store audit failed: {audit}")
    if failed or len(died) > planned:  # beyond the plan's crashes: a robot process failed on its own
        problems.append(f"{len(died)} robot deaths (the plan has {planned}); tracebacks in {', '.join(failed) or '-'}")
    if procs.get("memory_errors"):
        problems.append(f"memory errors {procs['memory_errors']}")
    done = f"{collected(got)} in {got['sim_time_s']:,.0f} s"
    seen = "; ".join(problems) or f"{plan.name} at x{speed:g}: {done}, audit ok, {len(died)} planned crash(es)"
    return Row("paced deployment with a fault plan", not problems, seen)


def fault_horizon_s(sc: Scenario) -> float:
    """When the scenario's last planned fault is over."""
    f = sc.params.faults
    return max(
        f.crash_at_s + max(f.crash_restart_s, 0.0),
        f.server_down_at_s + f.server_down_s,
        f.partition_at_s + f.partition_s,
        f.host_down_at_s + f.host_down_s,
    )


def check_memory(sc: Scenario) -> Row:
    """Many resources keep the swarm foraging: the largest brain, sampled as it runs (a
    brain over the cap ends the run: the check has failed)."""
    long = sc.replace(arena_m=8.0, robots=16, resources=400, time_limit_s=4000.0)
    t = Trial(long)
    largest, every = 0, round(500 / long.params.world.tick_s)
    while not t.finished and largest < MEMORY_CAP_BYTES:
        t.tick()
        if t.world.tick % every == 0:
            largest = max(largest, *(state_bytes(b) for b in t.brains))
    trips = int(t.world.nest_visits.sum())  # the world's count: a brain need not keep one
    largest = max(largest, *(state_bytes(b) for b in t.brains))
    under, enough, ended_s = largest < MEMORY_CAP_BYTES, trips > MEMORY_AFTER_TRIPS, t.world.tick * t.dt
    cap = f"{'<' if under else 'over'} {MEMORY_CAP_BYTES:,} B"
    seen = f"largest brain {largest:,} B {cap} after {trips} trips (at least {MEMORY_AFTER_TRIPS})"
    if not under:
        seen += f", at {ended_s:,.0f} s"
    elif not enough:
        seen += f" by {ended_s:,.0f} s: too few trips to judge"
    held = under and enough
    return Row("bounded memory", held, seen if held else "NOT: " + seen)


def observation_kinds(obs: Observation, trip: int) -> Iterator[tuple[str, Observation]]:
    """Every kind of wake a brain may get, made from a real one."""
    yield "as it came", obs
    yield "arrived", obs._replace(arrived=True)
    yield "picked up", obs._replace(picked_up=True, carrying=True, density=3)
    yield "delivered in the nest", obs._replace(delivered=True, in_nest=True, carrying=False)
    yield "in the nest", obs._replace(in_nest=True)
    yield "reply lost", obs._replace(server_lost=True)
    yield "reply: waypoint", obs._replace(reply=ServerReply(obs.robot_id, trip, True, waypoint=(1.0, -1.0)))
    yield "reply: block", obs._replace(reply=ServerReply(obs.robot_id, trip, True, block=(1, 1)))
    yield "reply: nothing", obs._replace(reply=ServerReply(obs.robot_id, trip, True))
    fields = {"sector": 2, "note": "a strategy's own"}
    yield "reply: fields", obs._replace(reply=ServerReply(obs.robot_id, trip, True, block=(1, 1), fields=fields))
    yield "reply: refused", obs._replace(reply=ServerReply(obs.robot_id, trip, False, error="rate: one upload a visit"))
    yield "reply: another trip", obs._replace(reply=ServerReply(obs.robot_id, trip + 7, True))


def check_observations(sc: Scenario, every: int = 40) -> Row:
    """A trial with lost and late messages; at every ``every``-th wake of each robot, a
    copy of its brain gets each kind of observation instead."""
    lossy = sc.with_overrides(**{"faults.uploads_loss": 0.3, "faults.assignments_loss": 0.3})
    t, tried, failures = Trial(lossy), 0, []
    for i, brain in enumerate(t.brains):
        t.brains[i] = _Probe(brain, every, failures, Judge(lossy, 0))
    while not t.finished and len(failures) < 3:  # a fault as it came ends the trial (the policy)
        t.tick()
    for p in t.brains:
        tried += p.tried if isinstance(p, _Probe) else 0
    kinds = len(list(observation_kinds(Observation(0, 0, 0.0, 0.0, 0.0, False, False), 0)))
    seen = f"{tried:,} answers checked: every wake, and every {every}th of each robot's in {kinds} kinds"
    return Row("every kind of observation", not failures, seen if not failures else "; ".join(failures[:3]))


class _Probe:
    """A brain whose answers are checked, with copies stepped on every kind of wake."""

    def __init__(self, brain, every: int, failures: list[str], judge: Judge):
        self.brain, self.every, self.failures, self.n, self.tried = brain, every, failures, 0, 0
        self.judge = judge
        # the configuration is shared by the copies; the generator is copied with the brain
        fields = vars(brain).values() if hasattr(brain, "__dict__") else ()
        self.shared = {id(x): x for x in fields if isinstance(x, (Scenario, Params))}

    def step(self, obs: Observation):
        self.n += 1
        kinds = (
            observation_kinds(obs, getattr(self.brain, "trip", 0))
            if self.n % self.every == 0
            else [("as it came", obs)]
        )
        answer = None
        for kind, o in kinds:
            b = self.brain if kind == "as it came" else copy.deepcopy(self.brain, dict(self.shared))
            try:
                cmd = self.judge.ask(b, o)  # the judge every harness runs
            except BrainFault as fault:
                self.failures.append(f"{kind} at tick {o.tick}: {fault.kind}: {fault.cause}")
                if kind == "as it came":
                    raise
                continue
            self.tried += 1
            if kind == "as it came":
                answer = cmd
        return answer

    def __getattr__(self, name):
        return getattr(self.brain, name)


CHECKS: list[tuple[str, str, Callable[[Scenario], Row]]] = [
    ("api", "meets the API", check_api),
    ("repeatable", "same seed, same record", check_repeatable),
    ("observations", "every kind of observation", check_observations),
    ("memory", "bounded memory", check_memory),
    ("lockstep", "lockstep deployment = in-process", check_lockstep),
    ("paced", "paced deployment with a fault plan", check_paced_faults),
]


def run_checks(
    sc: Scenario,
    skip: tuple[str, ...] = (),
    report: Callable[[Row, float], None] | None = None,
    plan: Path = CHAOS,
    speed: float = 20.0,
) -> list[Row]:
    """Every check's row in order; a check that raises is a row that did not hold."""
    known(CHECKS, skip)
    if "paced" not in skip:
        load_fault_plan(plan, sc)  # a plan that cannot be read: its line before any check runs
    return run_rows(CHECKS, lambda name, fn: fn(sc, plan, speed) if name == "paced" else fn(sc), skip, report)


def known(checks, skip: tuple[str, ...]) -> None:
    unknown = sorted(set(skip) - {name for name, _, _ in checks})
    if unknown:
        raise ScenarioError(f"--skip {unknown[0]}: no such check (the checks: {', '.join(n for n, _, _ in checks)})")


def run_rows(checks, call, skip: tuple[str, ...] = (), report: Callable[[Row, float], None] | None = None) -> list[Row]:
    """Each check's row in order, ``call(name, fn)`` running it (check-controller's and
    check-server's alike): a check that raises is a row that did not hold, and an "api"
    row that does not hold ends the table (nothing else can run; the row says why)."""
    rows = []
    for name, title, fn in checks:
        if name in skip:
            continue
        t0 = time.perf_counter()
        try:
            row = call(name, fn)
        except ControllerError as exc:  # a controller or a strategy that cannot be used
            if name != "api":
                raise
            row = Row(title, False, str(exc)[:300])
        except ScenarioError:
            raise
        except Exception as exc:
            row = Row(title, False, f"{type(exc).__name__}: {exc}"[:300])
        rows.append(row)
        if report:
            report(row, time.perf_counter() - t0)
        if name == "api" and not row.held:
            break
    return rows


def collected(record: dict[str, Any]) -> str:
    t = record.get("completion_time_s")
    return f"{record['collected']}/{record['resources']} collected" + (f" by {t:,.0f} s" if t else "")
