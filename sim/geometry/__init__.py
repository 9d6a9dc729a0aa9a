"""sim.geometry."""
