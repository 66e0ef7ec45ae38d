"""The command line checks its values at the door: a bad one is its error line first, exit
2, and no process started."""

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
    (["sweep", "x.toml", "--flush-s", "nan"], "argument --flush-s: nan: must be above 0"),
    (["check-controller", "cpfa", "--speed", "inf"], "argument --speed: inf: must be above 0"),
    (["host", "--deploy", "d.toml", "--host", "a", "--mem-mib", "64"], "argument --mem-mib: 64: must be at least 128"),
    (["up", "--robots", "many"], "argument --robots: invalid int value: 'many'"),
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
