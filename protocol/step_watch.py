"""A brain's ``step()`` ended when it runs over its CPU budget, in whatever thread it runs.

One watchdog thread a process looks, every ``POLL_S``, at the steps under way (one a
thread: the in-process engine's trials in a Dask worker's threads, a robot process's
main thread) and raises ``StepTimeout`` in the thread of one that has used more CPU
than its budget since it was first seen (CPython's ``PyThreadState_SetAsyncExc``: the
exception lands at the thread's next bytecode). CPU time, not wall time: a step on a
machine whose cores are all busy is slow, not the brain's fault; and a pure-Python loop
that never returns is ended the same way in every harness. A step blocked in a system
call (``time.sleep``, a socket) uses no CPU and is not ended here; in a deployment the
world's lockstep deadline stalls its robot (docs/controllers.md).

The hot path is a dict entry a step and a lock at its end: no clock is read there.
"""

from __future__ import annotations

import ctypes
import itertools
import threading
import time

from protocol.process import DEADLINE_STACK

POLL_S = 0.05


class StepTimeout(BaseException):
    """Raised in a step over its budget. A BaseException, so that a brain's own ``except
    Exception`` does not swallow it (and should a bare ``except`` do so, it comes again)."""


_lock = threading.Lock()
_steps: dict[int, tuple[int, float]] = {}  # thread ident -> (the step's serial, its budget)
_serials = itertools.count()  # next() on it is atomic
_watcher: threading.Thread | None = None


class StepWatch:
    """``with watch: brain.step(obs)`` raises StepTimeout once the step has used
    ``budget_s`` of its thread's CPU time."""

    __slots__ = ("budget_s",)

    def __init__(self, budget_s: float):
        self.budget_s = budget_s

    def __enter__(self) -> StepWatch:
        # no lock: one dict store is atomic, and the watcher reads a copy
        _steps[threading.get_ident()] = (next(_serials), self.budget_s)
        if _watcher is None:
            _start_watcher()
        return self

    def __exit__(self, *exc) -> None:
        with _lock:  # held by the watcher while it raises: a step it ends is still under way
            _steps.pop(threading.get_ident(), None)


def _start_watcher() -> None:
    global _watcher
    with _lock:
        if _watcher is not None:
            return
        previous = threading.stack_size(DEADLINE_STACK)  # RLIMIT_DATA counts a thread's stack
        try:
            _watcher = threading.Thread(target=_watch, name="step-watch", daemon=True)
            _watcher.start()
        except RuntimeError:  # no thread to be had (a robot at its memory cap): unwatched
            pass
        finally:
            threading.stack_size(previous)


def _cpu(ident: int) -> float | None:
    try:
        return time.clock_gettime(time.pthread_getcpuclockid(ident))
    except (OSError, AttributeError):  # the thread is gone; or no thread clocks here
        return None


def _watch() -> None:
    first: dict[int, tuple[int, float]] = {}  # thread -> (serial, its CPU time when first seen)
    while True:
        time.sleep(POLL_S)
        with _lock:
            for ident in [i for i in first if i not in _steps]:
                del first[ident]
            for ident, (serial, budget) in list(_steps.items()):
                now = _cpu(ident)
                if now is None:
                    continue
                seen = first.get(ident)
                if seen is None or seen[0] != serial:
                    first[ident] = (serial, now)
                elif now - seen[1] >= budget:
                    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(ident), ctypes.py_object(StepTimeout))
