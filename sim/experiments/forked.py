"""Run jobs in forks of this process, each from the same memory image (Linux).

:func:`run_forked` forks one child per job *before* any of them runs, so every child starts
from exactly the image the caller had (a warmed-up SUMO simulation,
:mod:`sim.experiments.cell_group`): nothing the parent does after the forks (reading a
child's result, writing a file) can reach a later child. The children then run one at a
time, in order, as the parent lets each go.

Why an exact image and not just the same inputs: SUMO's traffic at shift levels with
``jmIgnoreFoeProb > 0`` depends on where its objects sit in memory (on this machine two runs of
one episode in fresh processes differ, the same two under ``setarch -R``, without address
randomization, agree, and a large allocation made before the world starts changes the
traffic too). A fork copies the addresses with the memory.

Each child, before it is let go:

- dies with the parent (``PR_SET_PDEATHSIG``), so a parent killed by the pool (Ctrl-C, a
  dead-worker restart) leaves no child behind;
- gives every regular file it inherited open for reading its own file offset (a fork shares
  the open file description, so SUMO's incremental read of a routes file in one child would
  move the offset under the next; see :func:`detach_read_offsets`).

A child that dies (a signal, an exit without a result) is reported to ``on_result`` as
``None`` with how it died; the others still run.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import pickle
import re
import signal
import stat
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from sim.errors import SimError

J = TypeVar("J")
PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
READY, GO = b"R", b"G"


def fork_supported() -> str | None:
    """Why :func:`run_forked` cannot run here (``None``: it can): it needs ``os.fork`` and
    Linux's ``/proc/self/fd``."""
    if not hasattr(os, "fork"):
        return "this platform has no fork()"
    if not os.path.isdir("/proc/self/fd"):
        return "no /proc/self/fd (Linux only)"
    return None


def _access_mode(fd: int) -> int | None:
    """``O_RDONLY``/``O_WRONLY``/``O_RDWR`` of ``fd`` from ``/proc/self/fdinfo``."""
    try:
        with open(f"/proc/self/fdinfo/{fd}") as fh:
            found = re.search(r"^flags:\s*([0-7]+)", fh.read(), re.MULTILINE)
    except OSError:
        return None
    return int(found.group(1), 8) & os.O_ACCMODE if found else None


def detach_read_offsets() -> int:
    """Give each regular file open read-only in this process a file description of its own at
    the same offset (same fd number, so its reader does not notice); returns how many.

    After a fork, parent and child share each open file's offset: a child reading on (SUMO
    loads routes in steps) would move the offset under its siblings. Deleted files cannot be
    reopened and stay shared.
    """
    count = 0
    for name in os.listdir("/proc/self/fd"):
        fd = int(name)
        try:
            path = os.readlink(f"/proc/self/fd/{fd}")
            if not path.startswith("/") or path.endswith(" (deleted)"):
                continue
            if not stat.S_ISREG(os.fstat(fd).st_mode) or _access_mode(fd) != os.O_RDONLY:
                continue
            offset = os.lseek(fd, 0, os.SEEK_CUR)
            fresh = os.open(path, os.O_RDONLY)
        except OSError:
            continue  # the listing's own fd, or a file gone meanwhile
        try:
            os.lseek(fresh, offset, os.SEEK_SET)
            os.dup2(fresh, fd, inheritable=os.get_inheritable(fd))
            count += 1
        finally:
            os.close(fresh)
    return count


def _die_with_parent(parent: int) -> None:
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


@dataclass
class _Child:
    """A waiting child and the parent's ends of its pipes (-1 once closed)."""

    pid: int
    go_w: int
    result_r: int

    def close_go(self) -> None:
        if self.go_w >= 0:
            os.close(self.go_w)
            self.go_w = -1

    def close_result(self) -> None:
        if self.result_r >= 0:
            os.close(self.result_r)
            self.result_r = -1


def _child_main(job: Any, run: Callable[[Any], Any], go_r: int, result_w: int, parent: int):
    """The child's whole life; never returns (``os._exit``: no atexit handler of the parent,
    such as closing libsumo or deleting the world's folder, runs in a child)."""
    code = 1
    try:
        _die_with_parent(parent)
        detach_read_offsets()
        os.write(result_w, READY)
        if os.read(go_r, 1) != GO:  # the parent gave up on this job
            os._exit(0)
        payload = pickle.dumps(run(job), protocol=pickle.HIGHEST_PROTOCOL)
        view = memoryview(payload)
        while view:
            view = view[os.write(result_w, view) :]
        code = 0
    except BaseException:  # noqa: BLE001 - reported to the parent as a child without result
        code = 1
    finally:
        os._exit(code)


def _read_all(fd: int) -> bytes:
    chunks = []
    while chunk := os.read(fd, 1 << 16):
        chunks.append(chunk)
    return b"".join(chunks)


def _how_it_died(status: int) -> str:
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        return f"killed by signal {sig} ({signal.Signals(sig).name})"
    return f"exit code {os.waitstatus_to_exitcode(status)} without a result"


def run_forked(
    jobs: Sequence[J],
    run: Callable[[J], Any],
    on_result: Callable[[J, Any, str | None], None],
) -> None:
    """Fork one child per job from this process' current image, then run them one at a time.

    Args:
        jobs: what each child gets (its own copy, as everything else).
        run: called in the child with its job; its return value must pickle. It must not
            rely on threads of the parent (a fork keeps only the calling thread).
        on_result: called in the parent, in job order, with ``(job, result, None)``, or
            ``(job, None, how it died)`` for a child that died without a result.

    Raises:
        SimError: forking is not supported here (:func:`fork_supported`).
    """
    why = fork_supported()
    if why is not None:
        raise SimError(f"cannot fork the warmed-up process: {why}")
    parent = os.getpid()
    children: list[_Child] = []
    try:
        for job in jobs:
            go_r, go_w = os.pipe()
            result_r, result_w = os.pipe()
            pid = os.fork()
            if pid == 0:
                for c in children:  # the parent's ends of its siblings' pipes
                    c.close_go()
                    c.close_result()
                os.close(go_w)
                os.close(result_r)
                _child_main(job, run, go_r, result_w, parent)
            os.close(go_r)
            os.close(result_w)
            children.append(_Child(pid, go_w, result_r))
        for c in children:  # every child has detached its offsets: none has read yet
            if os.read(c.result_r, 1) != READY:
                raise SimError(f"a forked child (pid {c.pid}) did not start")
        for job in jobs:
            c = children[0]
            with contextlib.suppress(BrokenPipeError):  # it died waiting: no result below
                os.write(c.go_w, GO)
            c.close_go()
            data = _read_all(c.result_r)
            _, status = os.waitpid(c.pid, 0)
            children.pop(0).close_result()
            if data and os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0:
                on_result(job, pickle.loads(data), None)
            else:
                on_result(job, None, _how_it_died(status))
    finally:
        for c in children:  # not run (an error or Ctrl-C in the parent): end them
            with contextlib.suppress(OSError):
                os.kill(c.pid, signal.SIGKILL)
            c.close_go()
            c.close_result()
            with contextlib.suppress(ChildProcessError, OSError):
                os.waitpid(c.pid, 0)
