"""The world: arena, resource placements, pymunk physics, sensing (core) and its node."""
