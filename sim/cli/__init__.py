"""sim.cli.app."""
