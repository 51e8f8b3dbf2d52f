"""Physics of the modular creatures: robots, arena, tasks, episodes, recording."""
