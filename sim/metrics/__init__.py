"""sim.metrics.episode."""
