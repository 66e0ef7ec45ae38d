"""How a node process settles in and ends, and what it measures of the machine it shares
(no Zenoh import here: a robot sets its memory cap first)."""

from __future__ import annotations

import faulthandler
import gc
import logging
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable

MEMORY_EXIT = 86  # a robot's exit code when it ran over its memory cap
BRAIN_FAULT_EXIT = 87  # a robot's exit code when its brain failed (protocol.judge): not restarted

SIGTERM_EXIT = 128 + signal.SIGTERM
EXIT_GRACE_S = 5.0  # how long a SIGTERM's unwinding may take before the process just ends


def settle_heap() -> None:
    """Leave what start-up built out of the cyclic collector's full passes from now on.

    A full collection scans every tracked object, on the main thread and holding the
    GIL: a 30-s run of the world at 256 robots had two, the largest 23 ms (whether
    inside the timed part was not measured); after the freeze a full pass takes ~1 ms."""
    gc.collect()
    gc.freeze()


def machine_busy_s() -> float:
    """CPU time the whole machine has spent busy so far, all cores added up: whatever
    runs beside the swarm competes with it too (a guest's time is already in user)."""
    import psutil  # here, not at the top: every robot imports this module, none needs it

    t = psutil.cpu_times()
    idle = t.idle + getattr(t, "iowait", 0.0) + getattr(t, "guest", 0.0) + getattr(t, "guest_nice", 0.0)
    return sum(t) - idle


class MachineLoad:
    """How busy the machine was, as a share of all its cores: over a whole run, and in
    its busiest ``window_s`` (a paced start-up's burst lasts about half a second)."""

    def __init__(self, window_s: float = 0.25):
        self.cores = os.cpu_count() or 1
        self.window_s = window_s
        self.start = self.last = (time.perf_counter(), machine_busy_s())
        self.peak = 0.0

    def tick(self) -> None:
        """Call often (once a tick): a reading once a window is over."""
        now = time.perf_counter()
        if now - self.last[0] >= self.window_s:
            here = (now, machine_busy_s())
            self.peak = max(self.peak, self._pct(self.last, here))
            self.last = here

    def _pct(self, since: tuple[float, float], end: tuple[float, float]) -> float:
        wall = end[0] - since[0]
        if wall <= 0:
            return 0.0
        # the kernel counts CPU time in ticks (10 ms): a quarter second can read over 100
        return round(min(100.0, 100.0 * (end[1] - since[1]) / (wall * self.cores)), 1)

    def summary(self) -> dict[str, float]:
        end = (time.perf_counter(), machine_busy_s())
        whole = self._pct(self.start, end)
        return {
            "machine_cores": self.cores,
            "machine_busy_pct": whole,
            # (a run shorter than one window: its whole)
            "machine_busy_peak_pct": self.peak if self.last != self.start else whole,
        }


def lower_priority(steps: int) -> None:
    """Run ``steps`` nice levels below the processes beside us, on Linux too.

    With the kernel's autogroup on (``/proc/sys/kernel/sched_autogroup_enabled``), the
    scheduler first shares the CPU between sessions, and a nice value only orders the
    threads within one; the launcher starts every node in a session of its own, so a
    plain ``os.nice`` changed nothing between a robot and the world. A session's group
    has a nice value of its own, set here as well, but only when this process leads its
    session: otherwise the group is, say, a user's terminal, shell included."""
    os.nice(steps)
    if os.getsid(0) == os.getpid():
        try:
            with open("/proc/self/autogroup", "w") as f:
                f.write(str(steps))
        except OSError:  # not Linux, or no autogroup in this kernel
            pass


def exit_on_sigterm() -> None:
    """SIGTERM unwinds the main thread once (sessions close, results are written).

    A repeated SIGTERM is ignored, so it cannot cut that unwinding short; and should the
    unwinding hang, or never start, the process still ends ``EXIT_GRACE_S`` after the
    signal (``_end_after_grace``)."""

    def on_sigterm(signum, frame):
        signal.signal(signum, signal.SIG_IGN)
        sys.exit(SIGTERM_EXIT)

    signal.signal(signal.SIGTERM, on_sigterm)
    _end_after_grace(signal.SIGTERM)
    # ``kill -USR1 <pid>`` writes every thread's Python stack to the node's log: how a
    # stalled node is looked into without stopping it
    faulthandler.register(signal.SIGUSR1, all_threads=True)


DEADLINE_STACK = 256 * 1024  # RLIMIT_DATA counts a thread's stack: not the default 8 MiB
_WAKERS: list = []


def wake_main_on_sigterm(wake) -> None:
    """``wake()`` is called as soon as SIGTERM arrives, from another thread. A main thread
    blocked on a lock (``queue.get()`` without a timeout) is not interrupted by a signal
    another thread received, and so would run no handler, write no result, and be ended
    by the deadline: the waker (put something in its queue, say) lets it run the handler."""
    _WAKERS.append(wake)


def _end_after_grace(signum: int) -> None:
    """A thread that ends the process ``EXIT_GRACE_S`` after ``signum`` arrives, whatever
    the main thread is doing then.

    Python runs a signal's handler on the main thread, between two bytecodes: a main thread
    inside a native call runs none until the call returns. A robot whose launcher had been
    SIGKILLed outlived it by 9-11 s, in ``zenoh.open``'s handshake with a listener that
    did not answer (tests/test_process.py). So the deadline does not wait for the handler:
    Python's C-level handler writes the signal's number to the wakeup pipe at once, and
    this thread, blocked on the pipe until then (no wake-ups), starts counting. It also
    covers an unwinding that hangs: a robot was once found orphaned in the interpreter's
    shutdown, waiting for zenoh-python's callback thread."""
    r, w = os.pipe()
    os.set_blocking(w, False)  # the C handler must never block on a full pipe
    signal.set_wakeup_fd(w, warn_on_full_buffer=False)

    def wait() -> None:
        while signum not in os.read(r, 64):  # one byte a signal: SIGINT's too
            pass
        for wake in list(_WAKERS):  # the main thread, if it waits on a lock, runs its handler now
            try:
                wake()
            except Exception:  # noqa: BLE001 - the deadline must come whatever a waker does
                pass
        time.sleep(EXIT_GRACE_S)
        faulthandler.dump_traceback(all_threads=True)  # where it hung, into the node's log
        os._exit(SIGTERM_EXIT)

    previous = threading.stack_size(DEADLINE_STACK)
    try:
        # a daemon: it must not hold the exit up itself
        threading.Thread(target=wait, name="sigterm-deadline", daemon=True).start()
    except RuntimeError:  # no thread to be had (a robot at its memory cap): the handler alone
        pass
    finally:
        threading.stack_size(previous)


def exit_now(main: Callable[[], int]) -> None:
    """Run a node's ``main`` and end the process at once with its exit code.

    By then the node has closed its session and written its result; a normal
    interpreter exit can still wait for ever on the non-daemon thread that
    zenoh-python keeps for a plain-Python callback (a server that got SIGTERM after
    its launcher was SIGKILLed did, in the test suite), and the process would
    outlive its run."""
    try:
        code = main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
    except BaseException:  # noqa: BLE001 - reported, then the process ends with 1
        traceback.print_exc()
        code = 1
    try:
        logging.shutdown()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
    finally:  # whatever is raised here, the process ends
        os._exit(code if isinstance(code, int) and 0 <= code < 256 else 1)
