"""The central server: visitation grid, block choice, pheromones, store (core) and node."""
