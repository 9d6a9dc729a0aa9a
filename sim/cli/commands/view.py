"""``predguard view FILE.rrd [--web] [--port P]``: open a recording in the Rerun viewer.

Runs the ``rerun`` binary bundled with the installed rerun-sdk (so viewer and recording
versions match). ``--web`` serves the web viewer on localhost only (for headless machines)
and prints the address to open; Ctrl-C stops it.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Annotated
from urllib.parse import quote

import typer

from sim.errors import SimError

RRD_MAGIC = b"RRF2"
"""First bytes of an ``.rrd`` file written by Rerun >= 0.x (the current stream format)."""
LOCALHOST = "127.0.0.1"


def rerun_binary() -> Path:
    """The ``rerun`` executable shipped in the ``rerun_cli`` package of the installed SDK."""
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return Path(override)
    try:
        import rerun_cli
    except ImportError as exc:
        raise SimError("the rerun viewer is not installed; expected the rerun-sdk package") from exc
    exe = Path(rerun_cli.__file__).parent / ("rerun.exe" if sys.platform == "win32" else "rerun")
    if not exe.exists():
        raise SimError(f"the rerun viewer binary is missing at {exe}; reinstall rerun-sdk")
    return exe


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
    """The argv that opens ``path``: native viewer, or web viewer bound to localhost."""
    exe = str(rerun_binary())
    if not web:
        return [exe, str(path)]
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
        argv = viewer_command(file, web=web, port=port, grpc_port=grpc_port)
        if web:
            typer.echo(f"serving {file} at {web_address(port, grpc_port)} (Ctrl-C to stop)")
        child = subprocess.Popen(argv)
        try:
            code = child.wait()
        except KeyboardInterrupt:
            child.terminate()
            child.wait(timeout=10)
            raise
        if code != 0:
            hint = " (no display? try --web)" if not web else ""
            raise SimError(f"the rerun viewer exited with code {code}{hint}")
