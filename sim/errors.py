"""The simulator's one user-facing error type."""

from __future__ import annotations


class SimError(Exception):
    """A user-facing simulator error (netconvert failure, unknown junction, SUMO fault ...).

    The message is one line; the CLI prints it and exits with code 2.
    """
