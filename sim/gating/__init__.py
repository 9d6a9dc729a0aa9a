"""sim.gating."""
