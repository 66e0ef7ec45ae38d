"""Each child's memory, sampled while the run goes: resident now, its peak, and private.

A slice at a time: all 258 processes of a 256-robot run at once took 13-16 ms of CPU in
one burst. Private memory (USS) means walking a process's page tables, ~0.6 ms a robot
(all 256 every second took 150-200 ms), so one child's is sampled a slice, in turn, and
every one's once more when the run has finished.
"""

from __future__ import annotations

import time

import psutil

from deploy.children import Child

SAMPLE_PERIOD_S = 1.0  # every child's resident memory once a period, in SLICES turns
SLICES = 10


class MemorySampler:
    def __init__(self):
        self.last_sample = 0.0
        self.sample_next = 0  # the first child of the next slice sampled
        self.uss_next = 0  # the next child whose private memory is sampled
        self.rss: dict[str, int] = {}  # each live child's resident memory when last sampled

    def due(self, now: float | None = None) -> bool:
        now = time.monotonic() if now is None else now
        if now - self.last_sample < SAMPLE_PERIOD_S / SLICES:
            return False
        self.last_sample = now
        return True

    def sample(self, children: list[Child], full: bool = False) -> None:
        """The next slice of the live children (all with ``full``): each one's resident
        memory now (``rss``, by name) and its peak resident memory (the kernel's
        high-water mark); and the private memory of the next child in turn (all)."""
        live = [c for c in children if c.proc is not None]
        if full:
            picked, uss = live, live
        else:
            start = self.sample_next % max(1, len(live))
            picked = (live[start:] + live[:start])[: -(-len(live) // SLICES)]
            self.sample_next = start + len(picked)
            self.uss_next %= max(1, len(live))
            uss = live[self.uss_next : self.uss_next + 1]
            self.uss_next += 1
        alive = {c.name for c in live}
        self.rss = {name: v for name, v in self.rss.items() if name in alive}
        for child in picked:
            try:
                self.rss[child.name] = rss = psutil.Process(child.proc.pid).memory_info().rss
            except (psutil.Error, OSError):
                continue
            child.peak_rss = max(child.peak_rss, rss, _high_water_rss(child.proc.pid))
        for child in uss:
            try:
                child.peak_uss = max(child.peak_uss, psutil.Process(child.proc.pid).memory_full_info().uss)
            except (psutil.Error, OSError):
                pass


def _high_water_rss(pid: int) -> int:
    """The kernel's peak resident set of a process (VmHWM), so a peak between samples counts;
    0 where /proc has no such line."""
    try:
        with open(f"/proc/{pid}/status", "rb") as f:
            for line in f:
                if line.startswith(b"VmHWM:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError):
        pass
    return 0
