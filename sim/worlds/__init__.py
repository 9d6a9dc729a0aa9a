"""sim.worlds."""
