"""sim.planning.planner."""
