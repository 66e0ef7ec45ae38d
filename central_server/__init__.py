"""The central server: visitation grid, block selection, pheromone waypoints, durable store."""
