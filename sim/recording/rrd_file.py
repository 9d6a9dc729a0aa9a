"""Checking and repairing ``.rrd`` files with the ``rerun`` binary of the installed SDK.

A recording whose writer was killed (SIGKILL, the OOM killer, a power cut) has no footer and
may end in a torn message; ``rerun rrd verify`` then fails with ``Missing RRD footer``.
:func:`repair` rewrites such a file from the messages it holds (``rerun rrd merge
--continue-on-error``), so that it verifies and opens like any other; the torn tail is lost.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from sim.errors import SimError

VERIFY_TIMEOUT_S = 120.0
"""Verifying or rewriting reads the whole file: generous for a multi-GB recording."""


def rerun_binary() -> Path:
    """The ``rerun`` executable shipped in the ``rerun_cli`` package of the installed SDK
    (``$RERUN_CLI_PATH`` overrides it). Raises SimError when it is missing."""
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


def _rerun(*args: str) -> subprocess.CompletedProcess:
    try:
        return subprocess.run(
            [str(rerun_binary()), *args],
            capture_output=True,
            text=True,
            timeout=VERIFY_TIMEOUT_S,
            check=False,
        )
    except subprocess.TimeoutExpired:
        raise SimError(f"rerun {args[0]} {args[1]} took over {VERIFY_TIMEOUT_S:g} s") from None


def verify_problem(path: Path) -> str | None:
    """None when ``rerun rrd verify`` accepts ``path``, else its first error line."""
    done = _rerun("rrd", "verify", str(path))
    if done.returncode == 0:
        return None
    lines = [ln.strip() for ln in (done.stderr + done.stdout).splitlines() if ln.strip()]
    return lines[0] if lines else f"rerun rrd verify exited with code {done.returncode}"


def is_footer_problem(problem: str) -> bool:
    """Whether a verify error says the file was cut short (no footer, torn tail)."""
    text = problem.lower()
    return "footer" in text or "manifest" in text or "unexpected end" in text or "eof" in text


def repair(path: Path) -> int:
    """Rewrite ``path`` (atomically) from the messages it holds; returns the new size in bytes.

    Raises:
        SimError: the rewrite failed or its result does not verify (``path`` is untouched).
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".repair.tmp")
    try:
        done = _rerun("rrd", "merge", "--continue-on-error", "-o", str(tmp), str(path))
        if done.returncode != 0 or not tmp.is_file():
            raise SimError(f"{path}: cannot rewrite the recording (rerun rrd merge failed)")
        problem = verify_problem(tmp)
        if problem is not None:
            raise SimError(f"{path}: the rewritten recording does not verify: {problem}")
        size = tmp.stat().st_size
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return size
