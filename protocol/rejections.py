"""Rejection logging that a flood cannot grow without bound: a count per reason, and a
few sample lines a second (the rest is summed up in the next line that is written)."""

from __future__ import annotations

import logging
import time
from collections import Counter

SAMPLES_PER_S = 3


class Rejections:
    def __init__(self, log: logging.Logger, per_s: int = SAMPLES_PER_S, clock=time.monotonic):
        self.log = log
        self.per_s = per_s
        self.clock = clock
        self.counts: Counter[str] = Counter()
        self.window = -1.0
        self.written = 0
        self.unwritten = 0

    def note(self, reason: str, text: str) -> None:
        """Count a rejection; log it if this second still has room for a sample."""
        self.counts[reason] += 1
        now = self.clock()
        if now - self.window >= 1.0:
            self.window, self.written = now, 0
        if self.written >= self.per_s:
            self.unwritten += 1
            return
        self.written += 1
        more = f" (and {self.unwritten} more not logged)" if self.unwritten else ""
        self.unwritten = 0
        self.log.warning("rejected %s%s", text[:300], more)
