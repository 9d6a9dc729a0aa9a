"""The ``predguard`` command line: one Typer app, one module per command in ``sim/commands``.

User errors of every package (bad scenario, bad data, unknown score, SUMO failure ...) are
printed as one line on stderr with exit code 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import importlib
import sys

import typer

from detectors.base import DetectorError
from predictors.base import PredictorError
from scenarios.errors import ScenarioError
from sim.errors import SimError

USER_ERRORS = (ScenarioError, PredictorError, DetectorError, SimError)

# Each module defines ``register(app)``; add a command by adding its module here.
COMMAND_MODULES: tuple[str, ...] = (
    "sim.cli.commands.scenario",
    "sim.cli.commands.view",
    "sim.cli.commands.collect",
    "sim.cli.commands.calibrate",
    "sim.cli.commands.calibrate_gate",
    "sim.cli.commands.evaluate",
    "sim.cli.commands.train",
    "sim.cli.commands.predict_eval",
    "sim.cli.commands.run",
    "sim.cli.commands.sweep",
)

app = typer.Typer(
    name="predguard",
    help="Closed-loop testbed: does a motion predictor's uncertainty warn in time under shift?",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

for _module in COMMAND_MODULES:
    importlib.import_module(_module).register(app)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    if debug:
        args.remove("--debug")
    try:
        app(args=args, prog_name="predguard", standalone_mode=False)
    except USER_ERRORS as exc:
        if debug:
            raise
        print(f"predguard: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("predguard: interrupted", file=sys.stderr)
        return 130
    except SystemExit as exc:  # typer/click exits (e.g. --help)
        return int(exc.code or 0)
    except Exception as exc:  # click usage errors come as ClickException
        import click

        if isinstance(exc, click.exceptions.ClickException):
            exc.show()
            return 2
        if isinstance(exc, click.exceptions.Abort):
            return 130
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main())
