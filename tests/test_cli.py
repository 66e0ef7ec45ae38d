"""The command line checks its values at the door: a bad one is its error line first, exit
2, and no process started."""

import sys
from pathlib import Path

import psutil
import pytest

from forage.cli import main

BAD = [
    (["up", "--clock", "paced", "--speed", "0"], "argument --speed: 0: must be above 0"),
    (["up", "--speed", "-2"], "argument --speed: -2: must be above 0"),
    (["up", "--deadline", "0"], "argument --deadline: 0: must be above 0"),
    (["up", "--mem-mib", "1"], "argument --mem-mib: 1: must be at least 128 MiB"),
    (["up", "--trace", "."], "argument --trace: .: is a directory, not a file to write"),
    (["up", "--trace", "no/such/t.trace"], "argument --trace: no/such/t.trace: its directory no/such does not exist"),
    (["up", "--robot-nice", "-3"], "argument --robot-nice: -3: must be at least 0"),
    (["replay", "x.trace", "--speed", "0"], "argument --speed: 0: must be above 0"),
    (["sweep", "x.toml", "--workers", "0"], "argument --workers: 0: must be at least 1"),
    (["sweep", "x.toml", "--flush-s", "nan"], "argument --flush-s: nan: must be a finite number"),
    (["sweep", "x.toml", "--flush-s", "-1"], "argument --flush-s: -1: must be at least 0"),
    (["check-controller", "cpfa", "--speed", "inf"], "argument --speed: inf: must be a finite number"),
    (["up", "--clock", "paced", "--speed", "inf"], "argument --speed: inf: must be a finite number"),
    (["up", "--robot-nice", "99"], "argument --robot-nice: 99: must be at most 19"),
    (["plot", "x.trace", "--dpi", "100000"], "argument --dpi: 100000: must be at most 1200"),
    (["dash", "--run", "r", "--connect", "http://foo"], "argument --connect: http://foo: not a Zenoh endpoint"),
    (["dash", "--run", "r", "--connect", "tcp/foo"], "argument --connect: tcp/foo: expected tcp/HOST:PORT"),
    (["host", "--deploy", "d.toml", "--host", "a", "--mem-mib", "64"], "argument --mem-mib: 64: must be at least 128"),
    (["up", "--robots", "many"], "argument --robots: invalid int value: 'many'"),
    (["sweep", "x.toml", "--out", "no/such/r.parquet"], "argument --out: no/such/r.parquet: its directory no/such"),
]


@pytest.mark.parametrize("argv, says", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_a_bad_value_is_one_error_line_first_and_nothing_starts(capsys, argv, says):
    before = psutil.Process().children(recursive=True)
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    assert psutil.Process().children(recursive=True) == before
    first, *rest = capsys.readouterr().err.splitlines()
    assert first.startswith(f"forage {argv[0]}: error: {says}"), first
    assert rest == [f"(usage: forage {argv[0]} --help)"]


def test_version_help_and_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.startswith("forage 0.1.0")
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for command in ("sim", "params", "sweep", "report", "check-controller", "demo", "up", "dash", "replay", "host"):
        assert f"    {command}" in out, command
    with pytest.raises(SystemExit):
        main(["up", "--help"])
    assert "(default: 1.0)" in capsys.readouterr().out


ROOT = Path(__file__).resolve().parent.parent
TRACE = ROOT / "tests" / "data" / "dashboard" / "run.trace"


def _one_line(capsys, argv, code: int) -> str:
    assert main(argv) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_a_file_that_is_not_a_trace_is_one_line(tmp_path, capsys):
    assert "README.md: not a trace of forage up --trace" in _one_line(capsys, ["replay", str(ROOT / "README.md")], 2)
    (tmp_path / "empty.trace").write_bytes(b"")
    assert "no frames" in _one_line(capsys, ["replay", str(tmp_path / "empty.trace")], 2)
    (tmp_path / "junk.trace").write_bytes(b"\xc1" * 64)  # a byte msgpack never uses
    assert "not a trace" in _one_line(capsys, ["replay", str(tmp_path / "junk.trace")], 2)


def test_a_trace_cut_off_plays_what_it_holds_and_says_so(tmp_path, capsys):
    data = TRACE.read_bytes()
    cut = tmp_path / "cut.trace"
    cut.write_bytes(data[: len(data) // 2])
    assert main(["replay", str(cut), "--speed", "1e6"]) == 1
    out = capsys.readouterr().out
    assert f"forage replay: {cut}: cut off after t = " in out


def test_a_file_that_is_not_results_is_one_line(tmp_path, capsys):
    import pandas as pd

    assert "not a Parquet results file" in _one_line(capsys, ["report", str(ROOT / "README.md")], 2)
    pd.DataFrame({"a": [1, 2]}).to_parquet(tmp_path / "other.parquet")
    assert "not a results file of forage sweep" in _one_line(capsys, ["report", str(tmp_path / "other.parquet")], 2)
    assert "not found" in _one_line(capsys, ["report", str(tmp_path / "none.parquet")], 2)


def test_a_ca_that_is_not_pem_is_one_line_and_writes_nothing(tmp_path, capsys):
    deploy = tmp_path / "d.toml"
    deploy.write_text((ROOT / "deploy" / "three_hosts.toml").read_text())
    readme = str(ROOT / "README.md")
    err = _one_line(capsys, ["certs", "--deploy", str(deploy), "--ca-cert", readme, "--ca-key", readme], 2)
    assert "--ca-cert" in err and "not a PEM certificate" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.toml"]


def test_a_scenario_file_with_a_typo_is_one_line_naming_the_file(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text("robots = 4\nrobts = 5\n")
    err = _one_line(capsys, ["sim", "--scenario", str(f)], 2)
    assert err.startswith(f"forage: scenario file {f}: robts: unknown scenario field")


def test_params_takes_a_built_in_algorithm_too(capsys):
    assert main(["params", "--algorithm", "cpfa"]) == 0
    out = capsys.readouterr().out
    assert "cpfa.p_give_up" in out and "plugin." not in out


def test_a_reader_that_stops_early_ends_the_command_without_a_word(root):
    import subprocess

    done = subprocess.run(
        f"{sys.executable} -m forage params | head -1", shell=True, cwd=root, capture_output=True, text=True
    )
    assert done.stdout.count("\n") == 1 and done.stderr == ""


def test_a_replay_into_a_pipe_prints_the_run_s_last_screen(capsys):
    assert main(["replay", str(TRACE)]) == 0
    out = capsys.readouterr().out
    assert "replay: " in out and "delivered 10/10" in out and "DONE" in out


def test_params_has_a_header_units_and_a_preset_s_own_values(capsys):
    assert main(["params"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["parameter", "paper", "value", "unit", "meaning"]
    assert any(line.startswith("robot.speed_mps") and " m/s " in line for line in lines)
    assert main(["params", "--preset", "canonical"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].split()[1:3] == ["canonical", "value"]
    assert "*: the canonical preset's value, not the parameter's own default" in out
    switch = next(line for line in out.splitlines() if line.startswith("cpfa.p_switch_search"))
    assert "*" in switch


def test_up_help_says_each_default(capsys):
    with pytest.raises(SystemExit):
        main(["up", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for said in ("robots in the swarm (default: 16)", "(default: lockstep)", "RLIMIT_DATA cap (default: none)"):
        assert said in text, said
    assert "(0: the same) (default: 0)" in text
