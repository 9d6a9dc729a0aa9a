"""Tests of the command line (sim/cli)."""
