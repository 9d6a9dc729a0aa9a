"""``predguard view FILE.rrd [--web] [--port P]``: open a recording in the Rerun viewer.

Runs the ``rerun`` binary bundled with the installed rerun-sdk (so viewer and recording
versions match). Both the native viewer's gRPC server and ``--web``'s HTTP and gRPC servers
listen on localhost only (Rerun's own default is every interface). A recording whose run was
killed (no footer) is rewritten first so that it verifies (:mod:`sim.recording.rrd_file`).
Ctrl-C or SIGTERM stops the viewer (the child is also asked to end if this process dies).
"""

from __future__ import annotations

import contextlib
import ctypes
import signal
import subprocess
import sys
from pathlib import Path
from typing import Annotated
from urllib.parse import quote

import typer

from sim.cli.interrupt import Interrupted
from sim.errors import SimError
from sim.recording.rrd_file import is_footer_problem, repair, rerun_binary, verify_problem

RRD_MAGIC = b"RRF2"
"""First bytes of an ``.rrd`` file written by Rerun >= 0.x (the current stream format)."""
LOCALHOST = "127.0.0.1"
PR_SET_PDEATHSIG = 1
CHILD_STOP_TIMEOUT_S = 10.0

__all__ = ["rerun_binary"]


def check_recording(path: Path) -> None:
    """Raise :class:`SimError` unless ``path`` is a readable Rerun recording (``.rrd``)."""
    if not path.exists():
        raise SimError(f"recording {path} does not exist; expected an .rrd file")
    if not path.is_file():
        raise SimError(f"recording {path} is not a file; expected an .rrd file")
    try:
        with path.open("rb") as handle:
            head = handle.read(len(RRD_MAGIC))
    except OSError as exc:
        raise SimError(f"cannot read recording {path}: {exc.strerror}") from exc
    if head != RRD_MAGIC:
        raise SimError(f"{path} is not a Rerun recording (no RRF2 header); expected an .rrd file")


def viewer_command(path: Path, *, web: bool, port: int, grpc_port: int) -> list[str]:
    """The argv that opens ``path``: native viewer or web viewer, servers bound to localhost."""
    exe = str(rerun_binary())
    if not web:
        return [exe, "--bind", LOCALHOST, "--port", str(grpc_port), str(path)]
    return [
        exe,
        "--serve-web",
        "--bind",
        LOCALHOST,
        "--web-viewer-port",
        str(port),
        "--port",
        str(grpc_port),
        str(path),
    ]


def ensure_footer(path: Path) -> str | None:
    """Rewrite a footerless recording (a killed run's) so that it verifies.

    Returns a one-line note when it rewrote the file, None when the file verified as it was.
    Raises SimError for a recording that is damaged otherwise or cannot be repaired.
    """
    problem = verify_problem(path)
    if problem is None:
        return None
    if not is_footer_problem(problem):
        raise SimError(f"{path}: not a readable Rerun recording: {problem}")
    size = repair(path)
    return (
        f"{path} had no footer (its run was killed before closing it); "
        f"rewrote it from the data it held ({size} bytes)"
    )


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    """Linux: the viewer gets SIGTERM when this process dies, even by SIGKILL."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def stop_child(child: subprocess.Popen) -> None:
    """Terminate the viewer and wait for it; kill it if it does not end in time."""
    if child.poll() is not None:
        return
    child.terminate()
    try:
        child.wait(timeout=CHILD_STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()


def web_address(port: int, grpc_port: int) -> str:
    """The URL a browser opens to see the served recording."""
    proxy = f"rerun+http://{LOCALHOST}:{grpc_port}/proxy"
    return f"http://{LOCALHOST}:{port}/?url={quote(proxy, safe='')}"


def register(app: typer.Typer) -> None:
    """Add the ``view`` command to the CLI."""

    @app.command("view")
    def view(
        file: Annotated[Path, typer.Argument(help="Recording (.rrd) written by run --record.")],
        web: Annotated[
            bool, typer.Option("--web", help="Serve the web viewer on localhost (headless).")
        ] = False,
        port: Annotated[
            int, typer.Option("--port", min=1, max=65535, help="Web viewer HTTP port (--web).")
        ] = 9090,
        grpc_port: Annotated[
            int,
            typer.Option("--grpc-port", min=1, max=65535, help="Data port of the web viewer."),
        ] = 9876,
    ) -> None:
        """Open the Rerun viewer on FILE (or serve it on localhost with --web)."""
        check_recording(file)
        if web and port == grpc_port:
            raise SimError(f"--port and --grpc-port must differ, both are {port}")
        note = ensure_footer(file)
        if note is not None:
            typer.echo(f"predguard: {note}", err=True)
        argv = viewer_command(file, web=web, port=port, grpc_port=grpc_port)
        if web:
            typer.echo(f"serving {file} at {web_address(port, grpc_port)} (Ctrl-C to stop)")

        def on_term(signum, frame):  # SIGTERM ends the viewer too, never orphans it
            raise KeyboardInterrupt

        previous = signal.signal(signal.SIGTERM, on_term)
        preexec = _die_with_parent if sys.platform.startswith("linux") else None
        child = subprocess.Popen(argv, preexec_fn=preexec)
        try:
            code = child.wait()
        except KeyboardInterrupt:
            stop_child(child)
            raise Interrupted(f"viewer stopped; {file} kept as it is") from None
        finally:
            signal.signal(signal.SIGTERM, previous)
            stop_child(child)
        if code != 0:
            hint = " (no display? try --web)" if not web else ""
            raise SimError(f"the rerun viewer exited with code {code}{hint}")
