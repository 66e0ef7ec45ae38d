"""How a node process ends (a SIGTERM unwinds it once, and nothing keeps it alive after),
and what it measures of its machine."""

import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from protocol.process import EXIT_GRACE_S, SIGTERM_EXIT, MachineLoad

NODE = """
import time
from protocol.process import exit_now, exit_on_sigterm

def main():
    exit_on_sigterm()
    try:
        print("ready", flush=True)
        time.sleep(60)
    finally:
        print("unwinding", flush=True)
        time.sleep({cleanup_s})
        print("unwound", flush=True)

exit_now(main)
"""


def _start(root, cleanup_s: float) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-c", NODE.format(cleanup_s=cleanup_s)], cwd=root, stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signal.SIGTERM)
    assert proc.stdout.readline().strip() == "unwinding"
    return proc


@pytest.mark.distributed  # starts a process
def test_a_second_sigterm_does_not_cut_the_unwinding_short(root):
    proc = _start(root, cleanup_s=0.5)
    proc.send_signal(signal.SIGTERM)  # while the first one's clean-up runs
    assert proc.stdout.readline().strip() == "unwound"
    assert proc.wait(timeout=10) == SIGTERM_EXIT


@pytest.mark.distributed  # starts a process
def test_a_sigterm_ends_the_process_even_when_its_unwinding_hangs(root):
    proc = _start(root, cleanup_s=600)
    try:
        assert proc.wait(timeout=EXIT_GRACE_S + 10) == SIGTERM_EXIT
    finally:
        proc.kill()


STUCK = """
import threading, time, zenoh
from protocol.process import exit_now, exit_on_sigterm

def main():
    exit_on_sigterm()
    # "ready" once the main thread is well inside the native call below
    threading.Timer(1.0, print, ("ready",), {{"flush": True}}).start()
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", '["tcp/127.0.0.1:{port}"]')
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("transport/unicast/open_timeout", "600000")
    try:
        zenoh.open(c)  # a listener that never answers: the handshake waits its timeout
    finally:
        print("unwinding", flush=True)

exit_now(main)
"""


@pytest.mark.distributed  # starts a process
def test_a_sigterm_ends_the_process_while_its_main_thread_is_inside_a_native_call(root):
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(1)
    port = silent.getsockname()[1]
    proc = subprocess.Popen(
        [sys.executable, "-c", STUCK.format(port=port)], cwd=root, stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == "ready"
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=EXIT_GRACE_S + 10) == SIGTERM_EXIT
        # ended by the deadline: the main thread never got to run the handler
        assert proc.stdout.read() == ""
    finally:
        proc.kill()
        silent.close()


def test_the_machine_load_is_a_share_of_all_cores_and_finds_its_busiest_window():
    load = MachineLoad(window_s=0.2)
    cpu0, t0 = time.process_time(), time.perf_counter()
    while time.perf_counter() - t0 < 0.5:  # one core kept busy by this very process
        load.tick()
    for _ in range(20):  # then a second of rest
        time.sleep(0.05)
        load.tick()
    own = 100.0 * (time.process_time() - cpu0) / ((time.perf_counter() - t0) * os.cpu_count())
    got = load.summary()
    assert got["machine_cores"] == os.cpu_count()
    # the machine is at least as busy as we made it (the kernel counts in 10-ms ticks) ...
    assert own - 5 <= got["machine_busy_pct"] <= 100.0
    # ... and its busiest window was the one core we kept busy, not the run's average
    assert 100.0 / os.cpu_count() - 10 <= got["machine_busy_peak_pct"] <= 100.0
    assert got["machine_busy_peak_pct"] >= got["machine_busy_pct"] - 5


def test_orphans_are_found_by_process_group_not_by_command_line(tmp_path):
    from deploy.run import orphans

    since = time.time()
    mark = f"run-{os.getpid()}-orphan-test"
    ours = subprocess.Popen(  # a child's grandchild, left behind in the child's process group
        [
            sys.executable,
            "-c",
            "import subprocess, sys, time; "
            "subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)']); time.sleep(60)",
        ],
        start_new_session=True,
    )
    stranger = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)", mark])  # names the run only
    try:
        deadline = time.monotonic() + 10
        while len(orphans({ours.pid}, since)) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        found = orphans({ours.pid}, since)
        assert ours.pid in found and len(found) == 2 and stranger.pid not in found
        assert orphans({ours.pid}, time.time() + 60) == []  # none started before the launcher was
    finally:
        os.killpg(ours.pid, signal.SIGKILL)
        stranger.kill()
        ours.wait()
        stranger.wait()
    deadline = time.monotonic() + 5
    while orphans({ours.pid}, since) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert orphans({ours.pid}, since) == []
