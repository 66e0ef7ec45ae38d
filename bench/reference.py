"""A same-run reference for every benchmark: this machine's speed drifts by up to 2x
between days (a shared VM), so each figure is printed beside one of these, measured in
the same run, and compared as a ratio.

* ``calibration_ms``: a fixed single-core workload shaped like the engine's hot loop
  (Python arithmetic and numpy calls on 16-element arrays), median of several repeats;
* ``inprocess_speed``: the in-process engine on the default scenario, one core.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from experiments.engine import run_trial
from protocol.scenario import Scenario


def _workload() -> float:
    rng = np.random.default_rng(0)
    z = rng.random(16) + 1j * rng.random(16)
    acc = 0.0
    for i in range(20_000):
        d = np.abs(z - z[i % 16])
        acc += float(d.min()) + (i % 7) * 0.5
        z = z + 1e-6j
    return acc


def calibration_ms(repeats: int = 5) -> float:
    """Median wall time of the fixed workload, in ms (lower: a faster machine)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        _workload()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def inprocess_speed(time_limit_s: float = 2000.0, seed: int = 0) -> float:
    """Simulated seconds per wall second of the in-process engine, default scenario."""
    rec = run_trial(Scenario(seed=seed, time_limit_s=time_limit_s))
    return rec["sim_time_s"] / rec["wall_s"]


def line() -> str:
    return f"same-run reference: calibration {calibration_ms():.1f} ms, in-process engine {inprocess_speed():,.0f}x"
