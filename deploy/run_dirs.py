"""Run directories: where a run keeps its logs, store, credentials and record, readable by
its user alone; and the connection file an outside client reads from one."""

from __future__ import annotations

import json
import os
import shutil
import stat
import tempfile
import time
from pathlib import Path
from typing import Any

from protocol.keys import RUN_NAME

# a run without --run-dir keeps its logs, store and record for inspection under RUNS_DIR;
# the newest RUNS_KEPT stay, older ones go when a run starts (tests and benchmarks made
# hundreds), but never one touched within RUNS_IDLE_S: a live run rewrites its progress file.
# One per user: a shared temp dir would let one user's runs block (or prune) another's
RUNS_DIR = Path(tempfile.gettempdir()) / (f"forage-runs-{os.getuid()}" if hasattr(os, "getuid") else "forage-runs")
RUNS_KEPT = 20
RUNS_IDLE_S = 3600.0
PRIVATE_UMASK = 0o077  # every file a run's processes make: their user's alone
CONNECT_MAX_BYTES = 64 * 1024
CREDENTIALS_MAX_BYTES = 4 * 1024
ENDPOINT_KINDS = ("tcp/", "tls/", "unixsock-stream/")  # what the launcher writes


class RunDirError(ValueError):
    """A directory a run may not use, with what to do about it."""


def check_private(path: Path, what: str) -> None:
    """``path`` must be a real directory of this user's that no other user may write (as
    ssh asks of its own files): another user could swap a run's files otherwise."""
    if not hasattr(os, "getuid"):
        return
    st = path.lstat()
    if not stat.S_ISDIR(st.st_mode):
        raise RunDirError(f"{what} {path} is not a directory (a link or a file): remove it, or name another")
    if st.st_uid != os.getuid():
        raise RunDirError(f"{what} {path} belongs to uid {st.st_uid}, not to you: remove it, or name another")
    if st.st_mode & 0o022:
        mode = stat.S_IMODE(st.st_mode)
        raise RunDirError(f"{what} {path} may be written by other users (mode {mode:o}): chmod go-w {path}")


def check_folders_above(path: Path, what: str) -> None:
    """Every folder above ``path``, as written and as its links resolve, must be this
    user's or root's and not writable by others unless sticky: whoever may write one may
    rename what is below it and put their own in its place. OpenSSH asks the same of the
    folders above its key files (openssh-portable, misc.c, ``safe_path``)."""
    if not hasattr(os, "getuid"):
        return
    uid = os.getuid()
    folders = [*path.absolute().parents, *Path(os.path.realpath(path)).parents]
    for folder in dict.fromkeys(folders):
        try:
            st = folder.stat()
        except OSError:
            continue  # not there yet: made by us below a folder that is checked
        if st.st_uid not in (uid, 0):
            raise RunDirError(
                f"{what} {path}: the folder {folder} above it belongs to uid {st.st_uid}, not to you or root, "
                "who could put another directory in its place: name one elsewhere"
            )
        if st.st_mode & 0o022 and not st.st_mode & stat.S_ISVTX:
            mode = stat.S_IMODE(st.st_mode)
            raise RunDirError(
                f"{what} {path}: the folder {folder} above it may be written by other users and is not sticky "
                f"(mode {mode:o}), so another user could put another directory in its place: name one elsewhere"
            )


def new_run_dir(
    base: Path = RUNS_DIR, kept: int = RUNS_KEPT, idle_s: float = RUNS_IDLE_S, name: str | None = None
) -> Path:
    """A fresh run directory under ``base`` (made 0700, or checked to be private), after
    removing the old ones beyond the newest ``kept`` (this one included) that have been
    idle for ``idle_s``; named ``name`` (the run's, so that one is found by the other),
    or ``name`` and a random tail when that is taken."""
    try:
        base.mkdir(mode=0o700, parents=True)
    except FileExistsError:
        pass
    check_private(base, "the runs directory")
    check_folders_above(base, "the runs directory")
    runs = []
    for path in base.glob("run-*"):
        try:
            runs.append((path.stat().st_mtime, path))
        except OSError:  # another launcher removed it just now
            pass
    runs.sort(reverse=True)
    now = time.time()
    for mtime, path in runs[max(kept - 1, 0) :]:
        if now - mtime > idle_s and path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
    if name is not None and name.startswith("run-") and RUN_NAME.match(name):
        try:
            (base / name).mkdir(mode=0o700)
            return base / name
        except FileExistsError:
            return Path(tempfile.mkdtemp(prefix=f"{name}-", dir=base))
    return Path(tempfile.mkdtemp(prefix="run-", dir=base))


def given_run_dir(path: Path) -> Path:
    """A ``--run-dir``: an existing one must be private; a new one is made 0700, in a
    parent others may write only if it is sticky (as /tmp is: no one may rename it away)."""
    check_folders_above(path, "--run-dir")
    if path.exists() or path.is_symlink():
        check_private(path, "--run-dir")
        return path
    path.mkdir(mode=0o700, parents=True)
    path.chmod(0o700)  # whatever the umask let through
    return path


class ConnectError(ValueError):
    """A connection file that cannot be used, with what is wrong in one line."""


def read_connect(path: Path) -> dict[str, Any]:
    """A run's ``connect.json``, checked as any input: a small regular file holding the
    launcher's fields (run, endpoint, credentials, insecure), an endpoint of a kind the
    launcher writes, a credentials path that is a small regular file of this user's.

    The file, its run directory and every folder above are held to the run directory's own
    rules: a file another user could have written could send this user's credentials to
    an endpoint of theirs."""
    try:
        check_private(path.parent, "the run directory")
        check_folders_above(path.parent, "the run directory")
    except RunDirError as exc:
        raise ConnectError(str(exc)) from None
    data = _read_small(path, CONNECT_MAX_BYTES, "connection file", own=True)
    try:
        info = json.loads(data)
    except RecursionError:
        raise ConnectError(f"{path}: not a connection file (nested too deep)") from None
    except ValueError as exc:
        raise ConnectError(f"{path}: not JSON ({exc})") from None
    want = {"run": str, "endpoint": str, "credentials": (str, type(None)), "insecure": bool}
    if not isinstance(info, dict) or set(info) != set(want):
        raise ConnectError(f"{path}: must be a map of exactly {', '.join(want)}")
    for key, kind in want.items():
        if not isinstance(info[key], kind):
            raise ConnectError(f"{path}: {key} has the wrong type ({type(info[key]).__name__})")
    if not RUN_NAME.match(info["run"]):
        raise ConnectError(f"{path}: run {info['run'][:80]!r} is no run name")
    if not info["endpoint"].startswith(ENDPOINT_KINDS) or len(info["endpoint"]) > 300:
        raise ConnectError(f"{path}: endpoint must start with {', '.join(ENDPOINT_KINDS)}")
    if info["credentials"] is not None:
        check_credentials_file(Path(info["credentials"]))
    return info


def read_run_scenario(run_dir: Path):
    """The scenario a run directory's launcher wrote (scenario.json), checked as any input
    and held to the connection file's rules; None if it is not there or not one."""
    from dashboard.state import parse_scenario

    try:
        return parse_scenario(
            _read_small(run_dir / "scenario.json", CONNECT_MAX_BYTES, "scenario file", own=True).encode()
        )
    except ConnectError:
        return None


def check_credentials_file(path: Path) -> None:
    _read_small(path, CREDENTIALS_MAX_BYTES, "credentials file", own=True)


def _read_small(path: Path, limit: int, what: str, own: bool = False) -> str:
    """A regular file's text, refused unread if it is anything else or too long (a device
    or a pipe would be read for ever)."""
    try:
        st = path.lstat()
    except OSError as exc:
        raise ConnectError(f"{what} {path}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        raise ConnectError(f"{what} {path} is not a regular file")
    if own and hasattr(os, "getuid") and st.st_uid != os.getuid():
        raise ConnectError(f"{what} {path} is not yours (uid {st.st_uid})")
    if own and st.st_mode & 0o022:
        mode = stat.S_IMODE(st.st_mode)
        raise ConnectError(f"{what} {path} may be written by other users (mode {mode:o}): chmod go-w {path}")
    if st.st_size > limit:
        raise ConnectError(f"{what} {path} has {st.st_size} bytes, at most {limit}")
    try:
        with open(path, "rb") as f:
            return f.read(limit + 1).decode("utf-8", "replace")
    except OSError as exc:
        raise ConnectError(f"{what} {path}: {exc.strerror or exc}") from None
