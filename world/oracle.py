"""An oracle lower bound on completion time, from the resource positions alone.

If every robot knew every position, each resource would still need a round
trip from the nest's edge to within pick-up reach and back at full speed; the
swarm can at best split those trips evenly, and can never beat the longest
single trip. Turning, crowding and collisions are ignored, so the bound is
loose but physical: no algorithm can go below it.
"""

from __future__ import annotations

import numpy as np


def oracle_lower_bound(resources: np.ndarray, robots: int, speed: float, nest_radius: float, reach: float) -> float:
    """Seconds; ``resources`` are complex positions (x + iy) around the nest at 0."""
    one_way = np.maximum(np.abs(resources) - nest_radius - reach, 0.0)
    trips = 2.0 * one_way / speed
    if len(trips) == 0:
        return 0.0
    return float(max(trips.sum() / robots, trips.max()))
