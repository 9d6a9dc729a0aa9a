"""sim.recording.rerun_recorder."""
