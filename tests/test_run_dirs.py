"""Run directories: kept for inspection but not forever, their user's alone, and the
connection file an outside client reads from one."""

import json
import os
import shutil
import stat
import time

import pytest

from deploy.run_dirs import ConnectError, RunDirError, given_run_dir, new_run_dir, read_connect
from forage.cli import main


def _run(base, name, age_s):
    path = base / name
    (path / "logs").mkdir(parents=True)
    (path / "world.log").write_text("a log")
    then = time.time() - age_s
    os.utime(path, (then, then))
    return path


def test_old_idle_runs_beyond_the_newest_go_and_the_rest_stay(tmp_path):
    old = [_run(tmp_path, f"run-old{i:02d}", 7200 + 60 * i) for i in range(6)]  # 0 newest
    live = [_run(tmp_path, f"run-live{i}", 10 * i) for i in range(3)]  # touched just now
    other = tmp_path / "not-a-run"
    other.mkdir()
    os.utime(other, (0, 0))

    made = new_run_dir(tmp_path, kept=2, idle_s=3600)

    assert made.is_dir() and made.parent == tmp_path and made.name.startswith("run-")
    assert all(p.is_dir() for p in live)  # live runs stay, even beyond the kept count
    assert not any(p.exists() for p in old)  # idle and beyond the newest one: gone
    assert other.is_dir()  # not ours


def test_the_newest_runs_stay_however_old(tmp_path):
    old = [_run(tmp_path, f"run-{i:02d}", 7200 + 60 * i) for i in range(5)]

    new_run_dir(tmp_path, kept=3, idle_s=3600)

    assert [p.exists() for p in old] == [True, True, False, False, False]


# -- whose a run directory is ------------------------------------------------------------------


needs_root = pytest.mark.skipif(os.getuid() != 0, reason="needs root: makes files of the user nobody")


def _mode(path):
    return stat.S_IMODE(path.stat().st_mode)


def test_the_default_base_is_made_private_and_a_shared_one_is_refused_with_the_fix(tmp_path):
    base = tmp_path / "forage-runs"
    run = new_run_dir(base)
    assert _mode(base) == 0o700 and _mode(run) == 0o700
    base.chmod(0o777)
    with pytest.raises(RunDirError, match=rf"{base} may be written by other users \(mode 777\): chmod go-w"):
        new_run_dir(base)


def test_a_base_that_is_a_link_is_refused(tmp_path):
    (tmp_path / "elsewhere").mkdir(mode=0o700)
    (tmp_path / "forage-runs").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(RunDirError, match="is not a directory"):
        new_run_dir(tmp_path / "forage-runs")


@needs_root
def test_a_base_another_user_made_beforehand_is_refused(tmp_path):
    base = tmp_path / "forage-runs"
    base.mkdir()
    shutil.chown(base, user="nobody")  # as if nobody had made it, for every user to write
    base.chmod(0o777)
    with pytest.raises(RunDirError, match=rf"{base} belongs to uid \d+, not to you"):
        new_run_dir(base)


def test_a_given_run_dir_is_private_when_new_and_checked_when_it_exists(tmp_path):
    made = given_run_dir(tmp_path / "a" / "run")
    assert _mode(made) == 0o700
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o775)
    with pytest.raises(RunDirError, match="chmod go-w"):
        given_run_dir(shared)


def test_a_new_run_dir_may_not_sit_in_a_world_writable_directory_unless_it_is_sticky(tmp_path):
    open_dir = tmp_path / "open"
    open_dir.mkdir()
    open_dir.chmod(0o777)
    with pytest.raises(RunDirError, match="not sticky"):
        given_run_dir(open_dir / "run")
    open_dir.chmod(0o1777)  # as /tmp
    assert _mode(given_run_dir(open_dir / "run")) == 0o700


# -- what forage dash reads from a run directory ------------------------------------------------


def _connect(tmp_path, **change):
    creds = tmp_path / "observer.credentials"
    creds.write_text("observer:secret\n")
    creds.chmod(0o600)
    info = {"run": "run-1", "endpoint": "tcp/127.0.0.1:7447", "credentials": str(creds), "insecure": False}
    info.update(change)
    path = tmp_path / "connect.json"
    path.write_text(json.dumps(info))
    return path


def test_a_launchers_connection_file_is_read(tmp_path):
    assert read_connect(_connect(tmp_path))["run"] == "run-1"
    assert read_connect(_connect(tmp_path, endpoint="unixsock-stream/x.sock", credentials=None))


BAD_CONNECT = [
    ({"credentials": "/dev/zero"}, "is not a regular file"),  # an endless device: never read
    ({"credentials": "/"}, "is not a regular file"),
    ({"credentials": "/no/such/file"}, "No such file"),
    ({"endpoint": "udp/127.0.0.1:7447"}, "endpoint must start with"),
    ({"endpoint": 7447}, "endpoint has the wrong type"),
    ({"run": "../../etc"}, "is no run name"),
    ({"insecure": "no"}, "insecure has the wrong type"),
    ({"extra": 1}, "must be a map of exactly"),
]


@pytest.mark.parametrize("change, message", BAD_CONNECT)
def test_each_bad_connection_file_is_one_line_and_nothing_is_connected_to(tmp_path, capsys, change, message):
    _connect(tmp_path, **change)
    with pytest.raises(ConnectError, match=message):
        read_connect(tmp_path / "connect.json")
    assert main(["dash", "--run-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message.split()[0] in err and err.startswith("forage dash: ")


@pytest.mark.parametrize(
    "content, message",
    [("[1, 2]", "must be a map"), ("{not json", "not JSON"), ("x" * 70_000, "at most 65536")],
)
def test_a_connection_file_that_is_no_map_of_the_launchers_is_refused(tmp_path, content, message):
    (tmp_path / "connect.json").write_text(content)
    with pytest.raises(ConnectError, match=message):
        read_connect(tmp_path / "connect.json")


def test_a_connection_file_that_is_a_pipe_or_a_large_credentials_file_is_not_read(tmp_path):
    os.mkfifo(tmp_path / "connect.json")
    with pytest.raises(ConnectError, match="not a regular file"):
        read_connect(tmp_path / "connect.json")
    (tmp_path / "connect.json").unlink()
    path = _connect(tmp_path)
    (tmp_path / "observer.credentials").write_text("x" * 5000)
    with pytest.raises(ConnectError, match="at most 4096"):
        read_connect(path)


@needs_root
def test_a_credentials_file_of_another_user_is_refused(tmp_path):
    path = _connect(tmp_path)
    shutil.chown(tmp_path / "observer.credentials", user="nobody")
    with pytest.raises(ConnectError, match="is not yours"):
        read_connect(path)


def test_a_failed_run_s_cause_is_one_line(tmp_path):
    from deploy.run import failure_cause

    (tmp_path / "world.log").write_text(
        "starting\nTraceback (most recent call last):\nZeroDivisionError: division by zero\n"
    )
    assert failure_cause(tmp_path) == f"ZeroDivisionError: division by zero (logs in {tmp_path})"
    (tmp_path / "robot-2.log").write_text("robot 2: memory cap of 130 MiB (RLIMIT_DATA) exceeded\n")
    assert failure_cause(tmp_path).startswith("robot 2: memory cap of 130 MiB (RLIMIT_DATA) exceeded")
    assert failure_cause(tmp_path / "none") == f"see {tmp_path / 'none'}/world.log"


def test_forage_dash_on_a_finished_run_says_so(tmp_path, capsys):
    _connect(tmp_path)
    (tmp_path / "record.json").write_text("{}")
    assert main(["dash", "--run-dir", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err == f"forage dash: run run-1 has finished; its record: {tmp_path / 'record.json'}\n"


def test_forage_dash_where_nothing_listens_says_the_run_is_not_running(tmp_path, capsys):
    from protocol.session import free_port

    _connect(tmp_path, endpoint=f"tcp/127.0.0.1:{free_port()}")
    assert main(["dash", "--run-dir", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("forage dash: nothing listens at tcp/127.0.0.1:") and "run run-1 is not running" in err


# -- files and folders another local user may have planted -----------------------------------


@needs_root
def test_a_connection_file_another_user_planted_is_refused_and_nothing_is_connected_to(tmp_path, capsys):
    from protocol.session import free_port

    path = _connect(tmp_path, endpoint=f"tcp/127.0.0.1:{free_port()}")
    shutil.chown(path, user="nobody")  # their router, our credentials
    with pytest.raises(ConnectError, match=rf"connection file {path} is not yours \(uid \d+\)"):
        read_connect(path)
    for command in ("dash", "echo"):
        assert main([command, "--run-dir", str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "is not yours" in err and "nothing listens" not in err


@needs_root
def test_a_run_directory_of_another_user_holding_a_connection_file_is_refused(tmp_path):
    run = tmp_path / "run"
    run.mkdir(mode=0o755)
    path = _connect(run)
    shutil.chown(run, user="nobody")
    with pytest.raises(ConnectError, match=rf"the run directory {run} belongs to uid \d+, not to you"):
        read_connect(path)


def test_a_connection_file_others_may_write_or_in_a_directory_others_may_write_is_refused(tmp_path):
    path = _connect(tmp_path)
    path.chmod(0o666)
    with pytest.raises(ConnectError, match=r"may be written by other users \(mode 666\): chmod go-w"):
        read_connect(path)
    path.chmod(0o600)
    tmp_path.chmod(0o770)
    try:
        with pytest.raises(ConnectError, match=rf"the run directory {tmp_path} may be written by other users"):
            read_connect(path)
    finally:
        tmp_path.chmod(0o700)


@needs_root
def test_every_folder_above_a_run_dir_is_checked_not_only_its_parent(tmp_path):
    a = tmp_path / "A"
    (a / "B").mkdir(parents=True)
    shutil.chown(a, user="nobody")  # nobody may rename B and put their own in its place
    with pytest.raises(RunDirError, match=rf"the folder {a} above it belongs to uid \d+, not to you or root"):
        given_run_dir(a / "B" / "run")
    assert not (a / "B" / "run").exists()
    shutil.chown(a, user="root")
    a.chmod(0o777)
    with pytest.raises(RunDirError, match=rf"the folder {a} above it may be written by other users and is not sticky"):
        given_run_dir(a / "B" / "run")
    (a / "B" / "run").mkdir(mode=0o700)  # an existing run directory: the same
    with pytest.raises(RunDirError, match="is not sticky"):
        given_run_dir(a / "B" / "run")
    a.chmod(0o755)
    assert given_run_dir(a / "B" / "run") == a / "B" / "run"


def test_a_deeply_nested_connection_file_is_one_line(tmp_path, capsys):
    path = tmp_path / "connect.json"
    path.write_text("[" * 30_000 + "]" * 30_000)
    path.chmod(0o600)
    with pytest.raises(ConnectError, match="nested too deep"):
        read_connect(path)
    for command in ("dash", "echo"):
        assert main([command, "--run-dir", str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "nested too deep" in err, err


def test_a_run_s_directory_is_named_for_the_run_and_a_taken_name_gets_a_tail(tmp_path):
    first = new_run_dir(tmp_path, name="run-123-abcdef")
    assert first == tmp_path / "run-123-abcdef" and _mode(first) == 0o700
    again = new_run_dir(tmp_path, name="run-123-abcdef")
    assert again != first and again.name.startswith("run-123-abcdef-") and _mode(again) == 0o700
    assert new_run_dir(tmp_path, name="../escape").parent == tmp_path  # no name of a run: a fresh one


def test_a_run_directory_s_scenario_is_read_for_the_dashboard_and_junk_is_not(tmp_path):
    from deploy.run_dirs import read_run_scenario
    from protocol.scenario import Scenario

    sc = Scenario(robots=5, arena_m=8.0, time_limit_s=900.0)
    (tmp_path / "scenario.json").write_text(json.dumps(sc.to_dict()))
    (tmp_path / "scenario.json").chmod(0o600)
    assert read_run_scenario(tmp_path) == sc
    (tmp_path / "scenario.json").write_text('{"robots": "many"}')
    assert read_run_scenario(tmp_path) is None
    (tmp_path / "scenario.json").unlink()
    assert read_run_scenario(tmp_path) is None
