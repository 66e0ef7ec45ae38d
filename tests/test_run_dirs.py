"""Run directories of `forage up` without --run-dir: kept for inspection, but not forever."""

import os
import time

from deploy.run_dirs import new_run_dir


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
