"""The one error type of the scenarios package."""


class ScenarioError(Exception):
    """A scenario file that cannot be used: one line naming the file, the key and what was
    expected. The CLI prints it and exits with code 2."""
