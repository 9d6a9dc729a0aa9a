"""The ``predguard`` command line: one Typer app, one module per command in ``sim/commands``.

User errors of every package (bad scenario, bad data, unknown score, SUMO failure ...) are
printed as one line on stderr with exit code 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import importlib
import os
import sys
import threading

import typer

from detectors.base import DetectorError
from predictors.base import PredictorError
from scenarios.errors import ScenarioError
from sim.cli.interrupt import EXIT_INTERRUPTED, Interrupted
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


def _click_classes(name: str) -> tuple[type[BaseException], ...]:
    """``name`` (``ClickException``, ``Abort``, ``Exit``) from every click the installed Typer
    may raise: its bundled ``typer._click`` (Typer >= 0.20), the standalone ``click`` (older
    Typer), and Typer's own exceptions module. Usage errors are caught whichever one it is."""
    found: list[type[BaseException]] = []
    for module in ("typer._click.exceptions", "click.exceptions", "typer.exceptions"):
        try:
            cls = getattr(importlib.import_module(module), name, None)
        except ImportError:
            continue
        if isinstance(cls, type) and issubclass(cls, BaseException) and cls not in found:
            found.append(cls)
    return tuple(found)


CLICK_ERRORS = _click_classes("ClickException")
CLICK_ABORTS = _click_classes("Abort")
CLICK_EXITS = _click_classes("Exit")
EXIT_USAGE = 2


def _usage_line(exc: BaseException) -> str:
    """One line for a click usage error: the command, the message, where to read more."""
    ctx = getattr(exc, "ctx", None)
    command = getattr(ctx, "command_path", None) or "predguard"
    if type(exc).__name__ == "NoArgsIsHelpError":  # its message is the whole help text
        message = "missing command or arguments"
    else:
        format_message = getattr(exc, "format_message", None)
        message = format_message() if callable(format_message) else str(exc)
    message = " ".join(str(message).split())
    return f"{command}: error: {message} (see '{command} --help')"


def _exit_now_if_threads_would_hang() -> None:
    """After an interrupt, leave at once if a worker pool's manager thread is still alive.

    The interpreter joins such (non-daemon) threads at exit, and a process pool whose workers
    were terminated mid-start can leave its manager thread waiting forever: the command said
    what it kept and then never ended. Everything worth keeping is on disk by now (cells,
    shards and manifests are written atomically, recordings closed), so flush and exit.
    """
    stray = [
        t
        for t in threading.enumerate()
        if t is not threading.main_thread() and not t.daemon and t.is_alive()
    ]
    if stray:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(EXIT_INTERRUPTED)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code.

    0 on success; 2 with one line on stderr for a usage error (click's, whatever click Typer
    bundles) or a user error of any package (``USER_ERRORS``); 130 with one line saying what
    was kept when interrupted (Ctrl-C, SIGTERM during a long command). ``--debug`` re-raises
    user errors with their traceback.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    if debug:
        args.remove("--debug")
    try:
        code = app(args=args, prog_name="predguard", standalone_mode=False)
    except USER_ERRORS as exc:
        if debug:
            raise
        print(f"predguard: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return EXIT_USAGE
    except Interrupted as exc:
        print(f"predguard: interrupted: {exc}", file=sys.stderr)
        _exit_now_if_threads_would_hang()
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:  # outside a command's own handler (e.g. while importing)
        print("predguard: interrupted: nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except CLICK_ABORTS:  # an older Typer's spelling of KeyboardInterrupt
        print("predguard: interrupted: nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except CLICK_EXITS as exc:  # typer.Exit / ctx.exit (e.g. --help)
        return int(getattr(exc, "exit_code", getattr(exc, "code", 0)) or 0)
    except SystemExit as exc:
        return int(exc.code or 0)
    except CLICK_ERRORS as exc:
        if debug:
            raise
        print(_usage_line(exc), file=sys.stderr)
        return EXIT_USAGE
    # Non-standalone Typer returns the code of an Exit it caught, including the 130 it makes of
    # a KeyboardInterrupt it swallowed; our commands themselves return None.
    if isinstance(code, int) and not isinstance(code, bool) and code != 0:
        if code == EXIT_INTERRUPTED:
            print("predguard: interrupted: nothing was written", file=sys.stderr)
        return code
    return 0


if __name__ == "__main__":
    sys.exit(main())
