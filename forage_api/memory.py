"""The bounded-memory contract: a brain's state stays under a fixed cap however long it runs."""

from __future__ import annotations

from protocol.state_size import SHARED, state_bytes

# Per brain, measured by ``state_bytes`` once the swarm has made this many trips in all
# (tests/test_memory.py and ``forage check-controller`` both hold every brain to it):
# room for O(1) fields, 20 queued and 20 pending positions and a 3 x 3 block of cells.
MEMORY_CAP_BYTES = 12_000
MEMORY_AFTER_TRIPS = 150

__all__ = ["MEMORY_AFTER_TRIPS", "MEMORY_CAP_BYTES", "SHARED", "state_bytes"]
