"""What a command kept when it was interrupted (Ctrl-C, SIGTERM), for the CLI's last line.

Typer turns a ``KeyboardInterrupt`` raised inside a command into a bare exit code (or an
``Abort``, depending on its version), which loses what the command could say about its
partial results. A command therefore catches ``KeyboardInterrupt`` itself and raises
:class:`Interrupted` with one line saying what is on disk; :func:`sim.cli.app.main` prints it
and exits with code 130.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Callable, Iterator

EXIT_INTERRUPTED = 130
"""Exit code of an interrupted command (128 + SIGINT), as shells report a Ctrl-C."""


class Interrupted(Exception):  # noqa: N818 - it names the event, like KeyboardInterrupt
    """A command stopped by Ctrl-C or SIGTERM; the message says in one line what was kept.

    Deliberately not a ``KeyboardInterrupt``: Typer would swallow it into an exit code.
    """


@contextlib.contextmanager
def interruptible(kept: Callable[[], str]) -> Iterator[None]:
    """Turn Ctrl-C (and SIGTERM, which a plain process would die of silently) inside the block
    into :class:`Interrupted` with the line ``kept()`` returns at that moment.

    ``kept`` is called only on an interrupt, so it can count the results on disk then.
    """

    def on_term(signum, frame):  # SIGTERM as Ctrl-C: the same cleanup and message
        raise KeyboardInterrupt

    previous = None
    with contextlib.suppress(ValueError):  # not the main thread: leave SIGTERM alone
        previous = signal.signal(signal.SIGTERM, on_term)
    try:
        yield
    except KeyboardInterrupt:
        raise Interrupted(kept()) from None
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
