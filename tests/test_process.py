"""How a node process ends: a SIGTERM unwinds it once, and nothing keeps it alive after."""

import signal
import subprocess
import sys

from protocol.process import EXIT_GRACE_S, SIGTERM_EXIT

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
    proc = subprocess.Popen([sys.executable, "-c", NODE.format(cleanup_s=cleanup_s)], cwd=root,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signal.SIGTERM)
    assert proc.stdout.readline().strip() == "unwinding"
    return proc


def test_a_second_sigterm_does_not_cut_the_unwinding_short(root):
    proc = _start(root, cleanup_s=0.5)
    proc.send_signal(signal.SIGTERM)  # while the first one's clean-up runs
    assert proc.stdout.readline().strip() == "unwound"
    assert proc.wait(timeout=10) == SIGTERM_EXIT


def test_a_sigterm_ends_the_process_even_when_its_unwinding_hangs(root):
    proc = _start(root, cleanup_s=600)
    try:
        assert proc.wait(timeout=EXIT_GRACE_S + 10) == SIGTERM_EXIT
    finally:
        proc.kill()
