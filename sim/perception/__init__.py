"""sim.perception."""
