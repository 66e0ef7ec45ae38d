"""The Grid-based Complete Foraging Algorithm brain: the CPFA core built with the
visitation grid's parts, with GCFA+'s mechanisms (docs/gcfa_plus.md) among them.

GCFA adds to CPFA the bounded visit queue (one position every 25 s of searching, at most
Q_max), the frozen upload batch (resent unchanged until acknowledged), both in the visit
log (robot_agent/visit_queue.py), and the grid-guided search (robot_agent/block_search.py):
the server's least-visited block, its cells in the fixed counter-clockwise order, each
searched by the cell search (robot_agent/cell_search.py: GCFA's spiral, or GCFA+'s lane
sweep with ``plus.sweep``), then the random walk.

GCFA+'s robot-side switches are all off for GCFA (``algorithm = "gcfa_plus"`` reads them
from ``plus.*``): no_give_up, sense_travel, log_cells, resume, sweep_over_fidelity,
return_when_done. GCFA+'s server side (reserve_all, near_first) is the gcfa_plus server
strategy's. Within the paper's constraints either way: at most Q_max logged positions
plus O(1) state, uploads and assignments only in the nest, no robot-to-robot messages.
"""

from __future__ import annotations

from robot_agent.cpfa import CpfaBrain


class GcfaBrain(CpfaBrain):
    """CPFA built with the grid: its visit log and block search (nothing overridden)."""

    grid = True
