"""How many bytes a brain's state holds: the measure of the bounded-memory contract
(forage_api.memory) and of the judge's memory cap (protocol.judge)."""

from __future__ import annotations

import sys
from collections import deque

import numpy as np

from protocol.scenario import Params, Scenario

# configuration and generators are shared and handed in, not the brain's own state
SHARED = (Scenario, Params, np.random.Generator)


def state_bytes(obj, seen: set[int] | None = None) -> int:
    """The bytes ``obj`` holds, followed through containers, attributes and slots; what
    ``SHARED`` lists and classes count nothing."""
    seen = set() if seen is None else seen
    if id(obj) in seen or isinstance(obj, SHARED) or isinstance(obj, type):
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return obj.nbytes + sys.getsizeof(obj)
    size = sys.getsizeof(obj)
    if isinstance(obj, dict):
        size += sum(state_bytes(k, seen) + state_bytes(v, seen) for k, v in obj.items())
    elif isinstance(obj, (list, tuple, set, frozenset, deque)):
        size += sum(state_bytes(x, seen) for x in obj)
    elif hasattr(obj, "__dict__"):
        size += state_bytes(vars(obj), seen)
    elif hasattr(obj, "__slots__"):
        size += sum(state_bytes(getattr(obj, s), seen) for s in obj.__slots__ if hasattr(obj, s))
    return size
