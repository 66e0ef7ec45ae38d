"""The central server: visitation grid, block selection, pheromone waypoints, store (core) and node."""
