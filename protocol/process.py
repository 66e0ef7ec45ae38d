"""How a node process settles in and ends (no Zenoh import here: a robot sets its memory
cap first)."""

from __future__ import annotations

import gc
import logging
import os
import sys
import traceback
from collections.abc import Callable


def settle_heap() -> None:
    """Leave what start-up built out of the cyclic collector's full passes from now on.

    A full collection scans every tracked object, on the main thread and holding the
    GIL: a 30-s run of the world at 256 robots had two, the largest 23 ms (whether
    inside the timed part was not measured); after the freeze a full pass takes ~1 ms."""
    gc.collect()
    gc.freeze()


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
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code if 0 <= code < 256 else 1)
