"""Wake-to-answer latencies of a distributed run, bounded: the whole run's reservoir for
the record and the latest answers' for the live telemetry."""

from __future__ import annotations

from collections import deque
from itertools import islice
from typing import Any

import numpy as np

LATENCY_SAMPLES = 100_000  # a bounded reservoir of wake-to-answer latencies
LIVE_LATENCY_SAMPLES = 1_000


class Latencies:
    """Wake-to-answer latencies, bounded: the whole run's reservoir and the latest."""

    def __init__(self, dt: float):
        self.dt = dt
        self.sent: dict[int, float] = {}  # robot -> when its pending wake went out
        self.values: deque[float] = deque(maxlen=LATENCY_SAMPLES)
        self.ticks: deque[int] = deque(maxlen=LATENCY_SAMPLES)  # the tick of each
        self.handled: deque[float] = deque(maxlen=LATENCY_SAMPLES)  # to taken up

    def answered(self, rid: int, arrived: float, now: float, tick: int) -> None:
        sent = self.sent.pop(rid, None)
        if sent is not None:
            self.values.append(arrived - sent)
            self.handled.append(now - sent)
            self.ticks.append(tick)

    def live(self) -> dict[str, float]:
        """p50 and p99 of the latest answers, in ms."""
        lat = np.fromiter(islice(reversed(self.values), LIVE_LATENCY_SAMPLES), float) if self.values else np.zeros(1)
        return _percentiles_ms(lat)

    def summary(self) -> dict[str, Any]:
        """The whole run's figures for the record."""
        return {
            **_percentiles_ms(np.array(self.values) if self.values else np.zeros(1)),
            # without the first 5 simulated seconds: the time-0 decisions are one burst
            "latency_p99_after_5s_ms": self.p99_after(5.0),
            "latency_p99_worst_5s_ms": self.worst_window_p99(5.0),
            # wake to the main thread taking the answer up (its own delays included)
            "latency_handled_p99_ms": round(float(np.quantile(self.handled or [0.0], 0.99)) * 1e3, 3),
        }

    def p99_after(self, sim_s: float) -> float | None:
        first = round(sim_s / self.dt)
        lat = [v for v, t in zip(self.values, self.ticks) if t >= first]
        return round(float(np.quantile(lat, 0.99)) * 1e3, 3) if lat else None

    def worst_window_p99(self, window_s: float) -> float | None:
        """The highest p99 over consecutive ``window_s`` windows of simulated time (from
        the run's start; the last may be partial), by the tick an answer was taken up:
        whether the p99 stays low, not just on average over the run."""
        if not self.values:
            return None
        window = np.array(self.ticks) // round(window_s / self.dt)
        lat = np.array(self.values)
        return round(max(float(np.quantile(lat[window == w], 0.99)) for w in np.unique(window)) * 1e3, 3)


def _percentiles_ms(lat: np.ndarray) -> dict[str, float]:
    return {
        "latency_p50_ms": round(float(np.median(lat)) * 1e3, 3),
        "latency_p99_ms": round(float(np.quantile(lat, 0.99)) * 1e3, 3),
    }
