"""Pheromone waypoints: laid at finds, decaying exponentially, chosen by roulette."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Waypoint:
    x: float
    y: float
    laid_s: float  # simulated time of laying: weight 1 then, e^(-decay * age) after


class Pheromones:
    def __init__(self, decay: float, min_weight: float, capacity: int):
        self.decay = decay
        self.min_weight = min_weight
        self.capacity = capacity
        self.waypoints: list[Waypoint] = []

    def weight(self, w: Waypoint, now_s: float) -> float:
        return math.exp(-self.decay * max(0.0, now_s - w.laid_s))

    def evaporate(self, now_s: float) -> None:
        self.waypoints = [w for w in self.waypoints if self.weight(w, now_s) >= self.min_weight]

    def lay(self, x: float, y: float, now_s: float) -> None:
        self.evaporate(now_s)
        self.waypoints.append(Waypoint(float(x), float(y), float(now_s)))
        if len(self.waypoints) > self.capacity:  # bounded: the oldest (weakest) goes
            self.waypoints.pop(0)

    def choose(self, now_s: float, rng: np.random.Generator) -> tuple[float, float] | None:
        """A waypoint with probability proportional to its weight; not consumed."""
        self.evaporate(now_s)
        if not self.waypoints:
            return None
        weights = np.array([self.weight(w, now_s) for w in self.waypoints])
        k = int(np.searchsorted(np.cumsum(weights), rng.random() * weights.sum(), side="right"))
        w = self.waypoints[min(k, len(self.waypoints) - 1)]
        return w.x, w.y
