"""Controllers as plugins: found by name in every harness, refused in one line when unusable,
their parameters checked, hashed and recorded, and checked by ``forage check-controller``."""

import json
import re
from pathlib import Path

import psutil
import pytest

from experiments.controller_check import CHECKS, run_checks, small
from experiments.engine import run_trial
from forage.cli import main
from forage_api import MEMORY_AFTER_TRIPS, MEMORY_CAP_BYTES
from protocol.scenario import Scenario, ScenarioError, load_scenario
from robot_agent.registry import check, installed, resolve, typed

# A small controller of the API alone: out of the nest in a straight line, home when it
# finds something or gets there.
PLUGIN = """
import math

import forage_api as api


class Straight:
    PARAMS = (api.Param("leg_m", 1.5, "how far it goes out", 0.1, 10.0),)

    def __init__(self, setup):
        self.robot_id, self.boot_id, self.k, self.rng = setup.robot_id, setup.boot_id, setup.params, setup.rng
        self.half = setup.scenario.arena_m / 2 - 0.1
        self.trip, self.out = 0, None

    @property
    def queue_fill(self):
        return 0

    def step(self, obs):
        if obs.in_nest and not obs.carrying and self.out is None:
            self.trip += 1
            a, r = self.rng.uniform(-math.pi, math.pi), min(self.half, self.k.leg_m * (1 + self.trip % 3))
            self.out = (r * math.cos(a), r * math.sin(a))
            req = api.ServerRequest(self.robot_id, self.boot_id, self.trip)
            return api.Command(self.out, obs.tick + 8, sense=True, state="out", request=req)
        if obs.picked_up or (obs.arrived and self.out is not None):
            self.out = None
            return api.Command((0.0, 0.0), api.NEVER, state="home")
        return api.Command(self.out or (0.0, 0.0), obs.tick + 8, sense=self.out is not None, state="walk")
"""


def plugin(tmp_path, module: str, text: str = PLUGIN) -> str:
    (tmp_path / f"{module}.py").write_text(text)
    return f"{module}:Straight"


def one_line_refusal(capsys, argv) -> str:
    before = psutil.Process().children(recursive=True)
    assert main(argv) == 2
    assert psutil.Process().children(recursive=True) == before  # no process started
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


UNUSABLE = [
    ("unknown", None, None, "no such controller"),
    ("import", "import no_such_package_here\n", "", "failed: ModuleNotFoundError: No module named 'no_such"),
    ("no_step", "", "Straight.step = None\n", "has no step(observation) method"),
    ("params", "", "Straight.PARAMS = ('leg_m',)\n", "PARAMS must be a tuple of forage_api.Param"),
]


def _unusable(tmp_path, case, head, tail, command) -> str:
    if head is None:
        return "no_such_controller"
    return plugin(tmp_path, f"broken_{case}_{command.replace('-', '_')}", text=head + PLUGIN + tail)


@pytest.mark.parametrize("command", [["sim"], ["up", "--json"]])
@pytest.mark.parametrize("case, head, tail, says", UNUSABLE)
def test_an_unusable_controller_is_one_line_before_any_process(
    tmp_path, monkeypatch, capsys, command, case, head, tail, says
):
    monkeypatch.chdir(tmp_path)
    name = _unusable(tmp_path, case, head, tail, command[0])
    err = one_line_refusal(capsys, [command[0], "--algorithm", name, *command[1:]])
    assert says in err and "installed: cpfa, gcfa, gcfa_plus" in err, err


@pytest.mark.parametrize("case, head, tail, says", UNUSABLE)
def test_check_controller_on_an_unusable_controller_prints_its_table_and_exits_1(
    tmp_path, monkeypatch, capsys, case, head, tail, says
):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("COLUMNS", "400")  # the table's cells on one line each
    name = _unusable(tmp_path, case, head, tail, "check")
    before = psutil.Process().children(recursive=True)
    assert main(["check-controller", name, "--quiet"]) == 1
    assert psutil.Process().children(recursive=True) == before  # nothing else ran
    out = capsys.readouterr().out
    assert f"forage check-controller {name}" in out and "meets the API │ NO" in out, out
    assert says in out and "same seed" not in out


def test_check_controller_with_a_fault_plan_that_is_not_there_says_so_before_any_check(capsys):
    assert main(["check-controller", "cpfa", "--faults", "/nonexistent.toml"]) == 2
    said = capsys.readouterr()
    assert said.err.count("\n") == 1 and "/nonexistent.toml" in said.err, said.err
    assert said.out == ""  # no check ran (each says so as it ends)


@pytest.mark.parametrize(
    "setting, says",
    [
        ("plugin.leg_m=99", "plugin.leg_m: 99.0 is outside [0.1, 10.0]"),
        ("plugin.leg_m=far", "plugin.leg_m: expected a number, got 'far'"),
        (
            "plugin.legs=2",
            "plugin.legs: 'straight_params:Straight' declares no such parameter (it declares: plugin.leg_m)",
        ),
    ],
)
def test_a_bad_plugin_parameter_is_one_line_before_any_process(tmp_path, monkeypatch, capsys, setting, says):
    monkeypatch.chdir(tmp_path)
    name = plugin(tmp_path, "straight_params")
    err = one_line_refusal(capsys, ["up", "--algorithm", name, "--set", setting, "--json"])
    assert says in err, err


def test_a_built_in_takes_no_plugin_parameter(capsys):
    err = one_line_refusal(capsys, ["sim", "--algorithm", "cpfa", "--set", "plugin.leg_m=2"])
    assert "plugin.leg_m: 'cpfa' declares no such parameter (it declares: none)" in err


def test_plugin_parameters_are_typed_hashed_and_recorded(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    name = plugin(tmp_path, "straight_typed")
    (tmp_path / "s.toml").write_text(f'algorithm = "{name}"\nrobots = 4\narena_m = 6.0\n[params]\n"plugin.leg_m" = 2\n')
    from_file = typed(load_scenario(tmp_path / "s.toml"))
    from_text = typed(Scenario(algorithm=name, robots=4, arena_m=6.0).with_overrides(**{"plugin.leg_m": "2.0"}))
    assert from_file == from_text and from_file.hash() == from_text.hash()
    assert dict(from_file.overrides)["plugin.leg_m"] == 2.0
    record = run_trial(from_file.replace(resources=4, time_limit_s=300.0))
    assert record["controller_params"] == {"leg_m": 2.0}
    assert record["controller_api"] == "1.1" and record["controller_dist"] is None and record["controller_source"]
    builtin = run_trial(Scenario(algorithm="cpfa", robots=4, arena_m=6.0, resources=4, time_limit_s=300.0))
    assert not [k for k in builtin if k.startswith("controller")]


def test_forage_params_lists_a_plugin_s_parameters(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["params", "--algorithm", plugin(tmp_path, "straight_listed")]) == 0
    out = capsys.readouterr().out
    assert "plugin.leg_m" in out and "how far it goes out [0.1, 10.0]" in out
    assert main(["params"]) == 0
    assert f"controllers: {', '.join(installed())}" in capsys.readouterr().out


def test_a_module_class_in_the_working_directory_runs_in_process_and_is_found_again(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    name = plugin(tmp_path, "straight_here")
    c = check(small(name))
    assert c.root == str(tmp_path) and not c.built_in
    assert resolve(name) is c  # once a process
    assert run_trial(small(name).replace(time_limit_s=400.0))["collected"] >= 0


@pytest.mark.distributed
def test_a_module_class_that_is_not_installed_runs_in_forage_up_as_in_process(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    name = plugin(tmp_path, "straight_up")
    args = ["--algorithm", name, "--robots", "4", "--arena", "6", "--resources", "30", "--time-limit", "600"]
    assert main(["sim", *args, "--json"]) == 0
    expected = json.loads(capsys.readouterr().out)
    assert main(["up", *args, "--clock", "lockstep", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["harness"] == "distributed-lockstep" and got["collected"] > 0
    skip = {"wall_s", "harness", "counters", "git_dirty"}
    assert {k: got[k] for k in expected if k not in skip} == {k: v for k, v in expected.items() if k not in skip}


CHECK_NAMES = [name for name, _, _ in CHECKS]

# -- forage check-controller bites: each broken brain fails the check meant for it --------

GROWS = "self.seen = []\n"  # and step appends: state without bound
STEP_GROWS = "        self.seen.append((obs.x, obs.y, obs.tick))\n"
GLOBAL_RANDOM = "        import random\n        self.k = self.k._replace(leg_m=random.uniform(0.5, 3.0))\n"
NAN_ON_LOSS = "        if obs.server_lost:\n            return api.Command((float('nan'), 0.0), obs.tick + 1)\n"


def _with_step_prefix(text: str, prefix: str, init: str = "") -> str:
    text = text.replace(
        "        self.trip, self.out = 0, None\n", f"        self.trip, self.out = 0, None\n        {init}"
    )
    return text.replace("    def step(self, obs):\n", "    def step(self, obs):\n" + prefix)


@pytest.mark.slow
@pytest.mark.parametrize(
    "case, text, check",
    [
        ("grows", _with_step_prefix(PLUGIN, STEP_GROWS, GROWS), "memory"),
        ("global_random", _with_step_prefix(PLUGIN, GLOBAL_RANDOM), "repeatable"),
        ("nan", _with_step_prefix(PLUGIN, NAN_ON_LOSS), "observations"),
    ],
)
def test_check_controller_fails_the_brain_broken_for_each_check(tmp_path, monkeypatch, case, text, check):
    monkeypatch.chdir(tmp_path)
    name = plugin(tmp_path, f"straight_{case}", text=text)
    (row,) = run_checks(small(name), skip=tuple(c for c in CHECK_NAMES if c != check))
    assert not row.held, row
    if check == "memory":  # it says what it saw, and ends at the sample that broke the cap
        cap, trips = f"{MEMORY_CAP_BYTES:,}", MEMORY_AFTER_TRIPS
        said = rf"NOT: largest brain [\d,]+ B over {cap} B after \d+ trips \(at least {trips}\), at 500 s"
        assert re.fullmatch(said, row.seen), row.seen


@pytest.mark.slow
def test_check_controller_holds_for_a_sound_plugin(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    name = plugin(tmp_path, "straight_sound")
    rows = run_checks(small(name), skip=("lockstep", "paced"))
    assert [r.check for r in rows if not r.held] == [] and len(rows) == 4, rows


@pytest.mark.distributed
@pytest.mark.parametrize("name", ["cpfa", "gcfa", "gcfa_plus"])
def test_every_check_controller_row_holds_for_the_built_ins(name, capsys):
    """The built-ins are checked as a plugin is: every row, the deployments included (the
    paced one at 40x, for the test's time)."""
    assert main(["check-controller", name, "--speed", "40", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "NO" not in out and out.count("│ yes") == len(CHECKS), out


def test_an_unknown_check_is_refused():
    with pytest.raises(ScenarioError, match="--skip speed: no such check"):
        run_checks(small("cpfa"), skip=("speed",))


def test_the_docs_reference_is_the_code_s_own():
    from forage_api.reference import SERVER_TYPES, TYPES, fields, markdown, server_markdown

    doc = (Path(__file__).parent.parent / "docs" / "controllers.md").read_text()
    assert markdown() in doc and server_markdown() in doc
    types = (*TYPES, *SERVER_TYPES)
    undocumented = [(t.__name__, name) for t in types for name, _, _, comment in fields(t) if not comment]
    assert undocumented == []  # every field says what it is


def test_a_sweep_axis_sets_a_plugin_parameter_and_a_bad_value_stops_it_before_any_trial(tmp_path, monkeypatch):
    from experiments.sweep_file import load_sweep

    monkeypatch.chdir(tmp_path)
    name = plugin(tmp_path, "straight_swept")
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'seeds = 2\n[base]\nalgorithm = "{name}"\n[axes]\n"plugin.leg_m" = [1, 2.5]\n')
    trials = load_sweep(sweep).trials()
    assert sorted({dict(t.scenario.overrides)["plugin.leg_m"] for t in trials}) == [1.0, 2.5]
    assert len({t.scenario.hash() for t in trials}) == 2
    sweep.write_text(f'seeds = 2\n[base]\nalgorithm = "{name}"\n[axes]\n"plugin.leg_m" = [1, 20]\n')
    with pytest.raises(ScenarioError, match=r"plugin.leg_m: 20.0 is outside \[0.1, 10.0\]"):
        load_sweep(sweep)


# -- the judge: a failing brain is one verdict, named, in forage sim and check-controller ----

AFTER = "        if obs.tick > 40:\n"
BAD_BRAINS = [
    ("raises", AFTER + "            raise ZeroDivisionError('on purpose')\n", "raised: ZeroDivisionError: on purpose"),
    ("none", AFTER + "            return None\n", "not-a-command: step returned NoneType, not a Command"),
    (
        "nan",
        AFTER + "            return api.Command((float('nan'), 0.0), obs.tick + 1)\n",
        "out-of-range: target[0]=nan",
    ),
    ("past_wake", AFTER + "            return api.Command((0.0, 0.0), obs.tick - 1)\n", "past-wake: wake_tick"),
    ("outside", AFTER + "            return api.Command((40.0, 0.0), obs.tick + 1)\n", "out-of-arena: target (40, 0)"),
    ("never_answers", AFTER + "            while True:\n                pass\n", "no-answer: step() used 0.5 s of CPU"),
    (
        "over_memory",
        AFTER + "            self.hoard = getattr(self, 'hoard', []) + [bytes(1 << 16)]\n",
        "over-memory: its state holds",
    ),
]
IMPOSTOR = PLUGIN.replace("api.ServerRequest(self.robot_id, ", "api.ServerRequest(self.robot_id + 1, ")
IMPOSTOR_CASE = ("impostor", "", "impostor: a request as robot")


def _bad_brain(tmp_path, case, prefix) -> str:
    text = IMPOSTOR if case == "impostor" else _with_step_prefix(PLUGIN, prefix)
    return plugin(tmp_path, f"bad_{case}", text=text)


@pytest.mark.parametrize("case, prefix, says", [*BAD_BRAINS, IMPOSTOR_CASE])
def test_forage_sim_of_a_failing_brain_is_one_line_naming_the_robot_and_the_cause(
    tmp_path, monkeypatch, capsys, case, prefix, says
):
    monkeypatch.chdir(tmp_path)
    name = _bad_brain(tmp_path, case, prefix)
    assert main(["sim", "--algorithm", name, "--robots", "3", "--arena", "6", "--resources", "6"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert re.match(r"forage sim: robot \d's brain failed at tick \d+: ", err) and says in err, err


@pytest.mark.parametrize("case, prefix, says", [*BAD_BRAINS, IMPOSTOR_CASE])
def test_check_controller_s_observation_row_gives_the_judge_s_verdict(tmp_path, monkeypatch, case, prefix, says):
    monkeypatch.chdir(tmp_path)
    (row,) = run_checks(
        small(_bad_brain(tmp_path, case, prefix)), skip=tuple(c for c in CHECK_NAMES if c != "observations")
    )
    assert not row.held and "as it came at tick" in row.seen and says.split(":")[0] in row.seen, row


BOOT_READER = PLUGIN.replace(
    "        self.trip, self.out = 0, None\n",
    "        self.trip, self.out = 0, None\n"
    "        for _ in range(setup.boot_id % 7):  # a brain may read its boot id, as the docs allow\n"
    "            self.rng.random()\n",
)


@pytest.mark.distributed
def test_a_brain_that_reads_its_boot_id_runs_the_same_in_process_and_in_lockstep(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    name = plugin(tmp_path, "boot_reader", text=BOOT_READER)
    args = ["--algorithm", name, "--robots", "4", "--arena", "6", "--resources", "10", "--time-limit", "800"]
    assert main(["sim", *args, "--json"]) == 0
    expected = json.loads(capsys.readouterr().out)
    assert main(["up", *args, "--clock", "lockstep", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    skip = {"wall_s", "harness", "counters", "git_dirty"}
    assert {k: got[k] for k in expected if k not in skip} == {k: v for k, v in expected.items() if k not in skip}


def test_a_failed_brain_ends_the_run_at_its_tick_or_the_swarm_goes_on_without_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    prefix = "        if self.robot_id == 1 and obs.tick > 40:\n            raise ZeroDivisionError('on purpose')\n"
    name = plugin(tmp_path, "one_fails", text=_with_step_prefix(PLUGIN, prefix))
    sc = Scenario(algorithm=name, robots=3, arena_m=6.0, resources=6, time_limit_s=1500.0)
    stopped = run_trial(sc)
    [fault] = stopped["brain_faults"]
    assert fault["robot"] == 1 and fault["boot"] == 0 and fault["tick"] > 40 and fault["kind"] == "raised"
    assert fault["cause"] == "ZeroDivisionError: on purpose"
    assert stopped["sim_time_s"] == fault["tick"] * sc.params.world.tick_s  # the run ended at its tick
    went_on = run_trial(sc.with_overrides(**{"faults.brain_fault": "go-on"}))
    assert went_on["brain_faults"] == stopped["brain_faults"]
    assert went_on["sim_time_s"] > stopped["sim_time_s"] and 1 not in went_on["collected_by"][stopped["collected"] :]


@pytest.mark.distributed
@pytest.mark.parametrize(
    "case, prefix, says", [*BAD_BRAINS, IMPOSTOR_CASE], ids=[c[0] for c in [*BAD_BRAINS, IMPOSTOR_CASE]]
)
def test_a_failing_brain_is_the_same_verdict_and_record_in_forage_up_as_in_forage_sim(
    tmp_path, monkeypatch, capsys, case, prefix, says
):
    monkeypatch.chdir(tmp_path)
    one = prefix.replace("        if obs.tick > 40:\n", "        if self.robot_id == 1 and obs.tick > 40:\n")
    text = (
        IMPOSTOR.replace("self.robot_id + 1, ", "self.robot_id + (self.robot_id == 1), ")
        if case == "impostor"
        else None
    )
    name = plugin(tmp_path, f"up_{case}", text=text or _with_step_prefix(PLUGIN, one))
    args = ["--algorithm", name, "--robots", "3", "--arena", "6", "--resources", "6", "--json"]
    assert main(["sim", *args]) == 1
    said = capsys.readouterr()
    expected = json.loads(said.out)
    assert main(["up", *args, "--clock", "lockstep"]) == 1
    got_said = capsys.readouterr()
    got = json.loads(got_said.out)
    [fault] = got["brain_faults"]
    assert (
        got["brain_faults"] == expected["brain_faults"] and fault["robot"] == 1 and says.split(":")[0] == fault["kind"]
    )
    skip = {"wall_s", "harness", "counters", "git_dirty"}
    assert {k: got[k] for k in expected if k not in skip} == {k: v for k, v in expected.items() if k not in skip}
    line = f"robot 1's brain failed at tick {fault['tick']}: {fault['kind']}"
    assert f"forage sim: {line}" in said.err and f"forage up: {line}" in got_said.err


@pytest.mark.distributed
def test_a_brain_over_its_process_s_memory_cap_is_a_brain_fault_of_the_record(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    one = "        if self.robot_id == 1 and obs.tick > 40:\n            self.big = bytearray(300 << 20)\n"
    name = plugin(tmp_path, "up_big", text=_with_step_prefix(PLUGIN, one))
    args = ["--algorithm", name, "--robots", "3", "--arena", "6", "--resources", "6", "--json"]
    assert main(["up", *args, "--clock", "lockstep", "--mem-mib", "192"]) == 1
    said = capsys.readouterr()
    [fault] = json.loads(said.out)["brain_faults"]
    assert fault["robot"] == 1 and fault["kind"] == "over-memory" and "memory cap" in fault["cause"]
    assert f"forage up: robot 1's brain failed at tick {fault['tick']}: over-memory" in said.err


@pytest.mark.distributed
def test_a_failing_brain_ends_a_paced_run_too_by_the_conductor_s_rule(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    one = "        if self.robot_id == 1 and obs.tick > 40:\n            raise ZeroDivisionError('on purpose')\n"
    name = plugin(tmp_path, "paced_raises", text=_with_step_prefix(PLUGIN, one))
    args = ["--algorithm", name, "--robots", "3", "--arena", "6", "--resources", "6", "--time-limit", "3000"]
    assert main(["up", *args, "--clock", "paced", "--speed", "20", "--json"]) == 1
    said = capsys.readouterr()
    got = json.loads(said.out)
    [fault] = got["brain_faults"]
    assert fault["robot"] == 1 and fault["kind"] == "raised" and fault["cause"] == "ZeroDivisionError: on purpose"
    assert got["sim_time_s"] < fault["tick"] * 0.0625 + 30.0  # it ended then, not at the time limit
    assert f"forage up: robot 1's brain failed at tick {fault['tick']}: raised" in said.err
